"""What one ``Pipeline.plan`` call produced (:class:`PipelineResult`, its junction decisions) and what it leaves on
disk: the overlay PNG and the JSON record."""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from angionav.data.resize import Resize
from angionav.errors import ConfigError
from angionav.graph.types import VesselGraph
from angionav.planning import PlannedRoute
from angionav.visualize import DecisionMarker, draw_overlay, save_png


@dataclass
class CrossingDecision:
    """What the route did at one junction group it passed.

    Attributes:
        rc: (row, col) image pixels of the junction group.
        kind: "crossing" (apparent, the route should pass straight on) or "bifurcation".
        decision: e.g. "straight on" or "branch left 35 deg".
        probability: the model's probability for the continuation taken (None without a model).
        uncertain: True when ``|probability - 0.5| < uncertain_margin``: an operator should look here.
        unlikely: True when ``probability <= 0.5 - uncertain_margin``: the model advises against the continuation
            the route had to take (often a gap in the mask); an operator should look here too.
    """

    rc: tuple[float, float]
    kind: str
    decision: str
    probability: float | None
    uncertain: bool
    unlikely: bool = False


@dataclass
class PipelineResult:
    """Everything one ``plan`` call produced; coordinates are the image's own (row, col) pixels.

    Attributes:
        image: (H, W) float32 in [0, 1]; mask: (H, W) bool vessel mask (given or segmented).
        graph: the VesselGraph on the model grid (``resize`` maps between the grids).
        route: the planner's PlannedRoute (model grid).
        route_rc: (K, 2) float smoothed route; route_pixels_rc: (K', 2) int skeleton pixels of the route.
        length: route arc length, in ``length_unit`` ("mm" when the spacing is known, else "px").
        crossings: one CrossingDecision per junction group passed.
        timings: stage -> seconds ("load", "segmentation", "gaps", "graph", "patches", "gat", "planning", "total").
        off_mask: the route's stretches over gap edges or point extensions (``angionav.graph.gaps``), each
            {"kind", "mean_prob", "length_px" (image pixels), "rc" ((K, 2) image pixels)}.
        gap_edges: gap edges added to the graph (used by the route or not).
        via_rc: the via points the route passes, in order (``plan``'s ``via_xy``).
        settings: what made the route (``Pipeline.settings``): the mask's origin, the segmenter's run id, threshold,
            tiling, test-time augmentation and runtime, the reasoning run's id, the planner's options, the gap and
            graph settings.
    """

    source: str
    image: np.ndarray
    mask: np.ndarray
    graph: VesselGraph
    route: PlannedRoute
    route_rc: np.ndarray
    route_pixels_rc: np.ndarray
    source_rc: tuple[float, float]
    target_rc: tuple[float, float]
    length: float
    length_unit: str
    spacing: tuple[float, float] | None
    spacing_source: str
    resize: Resize
    crossings: list[CrossingDecision]
    frame: int = 0
    timings: dict[str, float] = field(default_factory=dict)
    off_mask: list[dict] = field(default_factory=list)
    gap_edges: int = 0
    settings: dict = field(default_factory=dict)
    via_rc: list[tuple[float, float]] = field(default_factory=list)

    def to_json(self) -> dict:
        """The JSON record: points as [x, y] image pixels, lengths in ``length_unit``."""
        xy = lambda rc: [round(float(rc[1]), 2), round(float(rc[0]), 2)]  # noqa: E731
        g = self.graph
        return {
            "image": self.source,
            "frame": self.frame,
            "image_size_wh": [self.image.shape[1], self.image.shape[0]],
            "model_grid_wh": [self.resize.model_shape[1], self.resize.model_shape[0]],
            "spacing_mm": None if self.spacing is None else list(self.spacing),
            "spacing_source": self.spacing_source,
            "planner": self.route.planner,
            "choice_probability": (
                None if self.route.choice_probability is None else round(self.route.choice_probability, 4)
            ),
            "source_xy": xy(self.source_rc),
            "target_xy": xy(self.target_rc),
            "via_xy": [xy(rc) for rc in self.via_rc],
            "length": round(self.length, 3),
            "length_unit": self.length_unit,
            "route_xy": [xy(p) for p in self.route_rc],
            "route_pixels_xy": [[int(c), int(r)] for r, c in self.route_pixels_rc],
            "nodes": [int(n) for n in self.route.nodes],
            "nodes_xy": [xy(self.resize.rc_to_original(g.node_rc[n])) for n in self.route.nodes],
            "crossings": [
                {
                    "xy": xy(c.rc),
                    "kind": c.kind,
                    "decision": c.decision,
                    "probability": None if c.probability is None else round(c.probability, 4),
                    "uncertain": c.uncertain,
                    "unlikely": c.unlikely,
                }
                for c in self.crossings
            ],
            "uncertain_crossings": sum(c.uncertain for c in self.crossings),
            "unlikely_crossings": sum(c.unlikely for c in self.crossings),
            "off_mask": [
                {
                    "kind": p["kind"],
                    "mean_prob": round(p["mean_prob"], 4),
                    "length_px": round(p["length_px"], 2),
                    "start_xy": xy(p["rc"][0]),
                    "end_xy": xy(p["rc"][-1]),
                }
                for p in self.off_mask
            ],
            "gap_edges_in_graph": self.gap_edges,
            "settings": self.settings,
            "timings_s": {k: round(v, 5) for k, v in self.timings.items()},
        }


def turn_taken(path_rc: np.ndarray, rc: np.ndarray, reach: int) -> str:
    """'straight on' or 'branch left/right N deg': direction change of the route around ``rc`` (row, col)."""
    i = int(np.argmin(np.linalg.norm(path_rc - rc, axis=1)))
    a, b = path_rc[max(0, i - reach)], path_rc[min(len(path_rc) - 1, i + reach)]
    d_in, d_out = path_rc[i] - a, b - path_rc[i]
    if np.linalg.norm(d_in) < 1e-6 or np.linalg.norm(d_out) < 1e-6:
        return "straight on"
    cos = float(np.dot(d_in, d_out) / (np.linalg.norm(d_in) * np.linalg.norm(d_out)))
    angle = float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
    if angle < 20.0:
        return "straight on"
    # (row, col) with rows pointing down: a positive cross product (x right, y down) is a right turn.
    cross = d_in[1] * d_out[0] - d_in[0] * d_out[1]
    return f"branch {'right' if cross > 0 else 'left'} {angle:.0f} deg"


def route_decisions(route: PlannedRoute, resize: Resize, margin: float) -> list[CrossingDecision]:
    """The planner's junction decisions in image pixels, with the turn taken and the uncertainty flag."""
    reach = max(4, int(round(12 * max(resize.factor))))
    path = route.pixel_path.astype(np.float64)
    out = []
    for d in route.decisions:
        p = d.get("probability")
        out.append(
            CrossingDecision(
                rc=tuple(float(v) for v in resize.rc_to_original(d["rc"])),
                kind="crossing" if d.get("is_crossing_predicted") else "bifurcation",
                decision=turn_taken(path, np.asarray(d["rc"]), reach),
                probability=p,
                uncertain=p is not None and abs(p - 0.5) < margin,
                unlikely=p is not None and p <= 0.5 - margin,
            )
        )
    return out


def safe_stem(name: str, max_length: int = 120) -> str:
    """A file-name stem from any text: letters, digits, ``-``, ``_`` and ``.`` are kept, every other
    character (``/``, ``\\``, ``:``, spaces, ...) becomes ``_``; leading dots go (no ``..`` or hidden files).

    ``"../../etc/passwd"`` -> ``"etc_passwd"``; ``"/abs/x"`` -> ``"abs_x"``; ``""`` -> ``"case"``.
    """
    stem = re.sub(r"[^A-Za-z0-9._-]+", "_", str(name)).strip("._") or "case"
    stem = re.sub(r"\.{2,}", ".", stem)
    return stem[:max_length]


def write_outputs(
    result: PipelineResult, out_dir: str | Path, stem: str = "route", reference_rc: np.ndarray | None = None
) -> tuple[Path, Path]:
    """Write ``<stem>.png`` (overlay) and ``<stem>.json`` (route record) under ``out_dir``; returns both paths.

    ``stem`` passes through :func:`safe_stem`, so nothing is written outside ``out_dir``.
    ``reference_rc``: an optional (K, 2) (row, col) true route to draw as dots (phantom cases know it).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = safe_stem(stem)
    if (out / stem).resolve().parent != out.resolve():  # safe_stem leaves no separator; belt and braces
        raise ConfigError(f"output name {stem!r} would leave out_dir {out}")
    g, rs = result.graph, result.resize
    markers = [
        DecisionMarker(
            c.rc,
            f"{c.kind[0].upper()}: {c.decision}"
            + ("" if c.probability is None else f" p={c.probability:.2f}")
            + (" !" if c.unlikely else ""),
            c.uncertain or c.unlikely,
        )
        for c in result.crossings
    ]
    n = len(result.crossings)
    title = f"{result.route.planner}: {result.length:.1f} {result.length_unit}, {n} junction{'' if n == 1 else 's'}"
    flagged = sum(c.uncertain or c.unlikely for c in result.crossings)
    if result.off_mask:
        title += f", {len(result.off_mask)} off-mask part{'' if len(result.off_mask) == 1 else 's'}"
    if result.route.choice_probability is not None:
        title += f", chooser p={result.route.choice_probability:.2f}"
    picture = draw_overlay(
        result.image,
        result.mask,
        [rs.rc_to_original(p) for p in g.edge_paths],
        rs.rc_to_original(g.node_rc),
        result.route_rc,
        result.source_rc,
        result.target_rc,
        markers,
        title + (f", {flagged} to check" if flagged else ""),
        reference_rc=reference_rc,
        off_mask=[(p["rc"], f"{p['kind'].replace('_', ' ')} p={p['mean_prob']:.2f}") for p in result.off_mask],
        via_rc=result.via_rc,
    )
    png = save_png(picture, out / f"{stem}.png")
    js = out / f"{stem}.json"
    js.write_text(json.dumps(result.to_json(), indent=1))
    return png, js
