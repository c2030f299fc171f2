"""Planning cases as JSON Lines, so users can plan and score their own.

One JSON object per line. Points are ``[x, y]`` pixels (x = column, y = row), as everywhere users see::

    {"id": "my-1", "image": "img/17.png", "mask": "masks/17.png",          # paths relative to the file
     "source": [250, 40], "target": [300, 410],
     "true_route": [[250, 40], [251, 41], ...],                             # optional, for target arrival
     "labels": "labels/17.npy",                                             # optional (H, W) int label map
     "crossings": [{"xy": [270, 200], "radius_px": 9, "vessels": [3, 7], "on_route": true}],
     "route_labels": [1, 3], "related": [[1, 3]],                           # optional, for disambiguation
     "spacing": [0.3, 0.3], "dataset": "user", "meta": {}}

Only ``image``, ``source`` and ``target`` are required. Built-in sources: ``"image": "phantom:<seed>"``
regenerates a phantom (``meta.phantom_config`` holds non-default generator settings, ``meta.mask_sha1``
the mask digest that detects a changed generator; mask and label map come with it) and ``"image": "arcade:<split>/<name>"`` reads ARCADE from a root given at load time.
An *apparent-crossing case* is one with at least one crossing with ``on_route`` true.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from angionav.planning.metrics import CaseCrossing


@dataclass
class Case:
    """A planning case (coordinates inside the package are (row, col)).

    Attributes:
        id: unique name. image: path / ``phantom:<seed>`` / ``arcade:<split>/<name>``; mask, labels: paths or None.
        source_rc, target_rc: (row, col) px. true_route_rc: (K, 2) float polyline or None.
        crossings: apparent crossings (see metrics.CaseCrossing). route_labels: labels of the true route.
        related: (ancestor, descendant) label pairs (a change between them is no vessel switch).
        spacing: (s_row, s_col) mm per px or None. dataset: "phantom", "arcade" or "user". meta: free dict.
        via_rc: points (row, col) the route must pass, in order (``plan.py``'s ``via``; the JSON's "via").
    """

    id: str
    image: str
    source_rc: tuple[float, float]
    target_rc: tuple[float, float]
    mask: str | None = None
    labels: str | None = None
    true_route_rc: np.ndarray | None = None
    crossings: list[CaseCrossing] = field(default_factory=list)
    route_labels: list[int] = field(default_factory=list)
    related: list[tuple[int, int]] = field(default_factory=list)
    spacing: tuple[float, float] | None = None
    dataset: str = "user"
    meta: dict = field(default_factory=dict)
    via_rc: list[tuple[float, float]] = field(default_factory=list)

    @property
    def is_crossing_case(self) -> bool:
        """True when the true route passes at least one apparent crossing."""
        return any(c.on_route for c in self.crossings)

    def related_pairs(self) -> set[frozenset[int]]:
        """``related`` as a set of unordered pairs."""
        return {frozenset((int(a), int(b))) for a, b in self.related}


def _xy(rc) -> list[float]:
    return [round(float(rc[1]), 2), round(float(rc[0]), 2)]


def _rc(xy, name: str = "point") -> tuple[float, float]:
    """[x, y] -> (row, col); exactly two finite numbers ("45", 12 and [1, "a"] are errors)."""
    ok = (
        isinstance(xy, (list, tuple))
        and len(xy) == 2
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in xy)
    )
    if not ok:
        raise ValueError(f"{name} must be [x, y] with two finite numbers, got {json.dumps(xy)}")
    return float(xy[1]), float(xy[0])


def case_to_json(case: Case) -> dict:
    """A Case as the JSON object of one line (optional fields left out when empty)."""
    out: dict = {"id": case.id, "image": case.image, "source": _xy(case.source_rc), "target": _xy(case.target_rc)}
    if case.via_rc:
        out["via"] = [_xy(p) for p in case.via_rc]
    if case.mask:
        out["mask"] = case.mask
    if case.labels:
        out["labels"] = case.labels
    if case.true_route_rc is not None:
        out["true_route"] = [_xy(p) for p in np.asarray(case.true_route_rc)]
    if case.crossings:
        out["crossings"] = [
            dict(
                xy=_xy(c.rc),
                radius_px=round(float(c.radius_px), 2),
                vessels=[int(v) for v in c.vessels],
                on_route=bool(c.on_route),
            )
            for c in case.crossings
        ]
    if case.route_labels:
        out["route_labels"] = [int(v) for v in case.route_labels]
    if case.related:
        out["related"] = [[int(a), int(b)] for a, b in case.related]
    if case.spacing is not None:
        out["spacing"] = [float(s) for s in case.spacing]
    out["dataset"] = case.dataset
    if case.meta:
        out["meta"] = case.meta
    return out


def case_from_json(obj: dict, where: str = "case") -> Case:
    """Parse one JSON object; raises ValueError naming ``where`` and the missing key or bad value."""
    if not isinstance(obj, dict):
        raise ValueError(f"{where}: a case must be a JSON object {{...}}, got {type(obj).__name__}")
    for key in ("image", "source", "target"):
        if key not in obj:
            raise ValueError(f"{where}: missing required key '{key}'")
    for key in ("image", "mask", "labels", "id"):
        if obj.get(key) is not None and not isinstance(obj[key], (str, int)):
            raise ValueError(f"{where}: '{key}' must be a string, got {json.dumps(obj[key])}")
    try:
        src, tgt = _rc(obj["source"], "source"), _rc(obj["target"], "target")
        via = obj.get("via") or []
        if not isinstance(via, list):
            raise ValueError(f"via must be a list of [x, y] points, got {json.dumps(via)}")
        via = [_rc(p, f"via point {i + 1}") for i, p in enumerate(via)]
        spacing = obj.get("spacing")
        if spacing is not None:
            spacing = _rc(spacing, "spacing")[::-1]
            if min(spacing) <= 0:
                raise ValueError(f"spacing must be > 0 mm per pixel, got {list(spacing)}")
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None
    route = obj.get("true_route")
    return Case(
        id=str(obj.get("id", where)),
        image=str(obj["image"]),
        source_rc=src,
        target_rc=tgt,
        mask=obj.get("mask"),
        labels=obj.get("labels"),
        true_route_rc=None if route is None else np.array([_rc(p) for p in route], dtype=np.float64).reshape(-1, 2),
        crossings=[
            CaseCrossing(
                rc=_rc(c["xy"]),
                radius_px=float(c.get("radius_px", 8.0)),
                vessels=tuple(int(v) for v in c["vessels"]),
                on_route=bool(c.get("on_route", False)),
            )
            for c in obj.get("crossings", [])
        ],
        route_labels=[int(v) for v in obj.get("route_labels", [])],
        related=[(int(a), int(b)) for a, b in obj.get("related", [])],
        spacing=spacing,
        dataset=str(obj.get("dataset", "user")),
        meta=dict(obj.get("meta", {})),
        via_rc=via,
    )


def write_cases(path: str | Path, cases: list[Case]) -> Path:
    """Write cases as JSON Lines (one object per line); creates the parent folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as fh:
        for case in cases:
            fh.write(json.dumps(case_to_json(case), separators=(",", ":")) + "\n")
    return path


def parse_case_lines(path: str | Path) -> list[tuple[int, Case | str]]:
    """Every non-blank line of a JSON Lines case file as (line number, Case) or (line number, error message).

    A bad line (not JSON, not an object, a missing key, a point that is not two finite numbers) does not stop
    the others; a case without ``id`` is called ``line<N>``.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"cannot read cases file {path}: {exc}") from None
    out: list[tuple[int, Case | str]] = []
    for n, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            obj = json.loads(line)
        except json.JSONDecodeError as err:
            out.append((n, f"{path.name} line {n}: not valid JSON ({err.msg})"))
            continue
        try:
            if isinstance(obj, dict) and "id" not in obj:
                obj = {**obj, "id": f"line{n}"}
            out.append((n, case_from_json(obj, where=f"{path.name} line {n}")))
        except (ValueError, TypeError, KeyError) as exc:
            out.append((n, str(exc)))
    return out


def read_cases(path: str | Path) -> list[Case]:
    """Read a JSON Lines case file; blank lines are skipped; errors name the file and line."""
    path = Path(path)
    cases = []
    for n, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            obj = json.loads(line)
        except json.JSONDecodeError as err:
            raise ValueError(f"{path}:{n}: not valid JSON ({err.msg})") from None
        cases.append(case_from_json(obj, where=f"{path}:{n}"))
    return cases


@dataclass
class CaseInputs:
    """What a case's files resolve to: image (H, W) float32 [0, 1], mask (H, W) bool or None, label map
    (H, W) int (-1 background) or None, spacing (s_row, s_col) mm/px."""

    image: np.ndarray
    mask: np.ndarray | None
    label_map: np.ndarray | None
    spacing: tuple[float, float]


def _read_array(path: Path) -> np.ndarray:
    if path.suffix == ".npy":
        return np.load(path)
    from angionav.data.io import load_image

    return load_image(path).image


def load_inputs(case: Case, base_dir: str | Path = ".", arcade_root: str | Path | None = None) -> CaseInputs:
    """Resolve a case's image, mask and label map (see the module docstring for the built-in sources)."""
    if case.image.startswith("phantom:"):
        from angionav.planning.phantom_truth import phantom_arrays

        return CaseInputs(
            *phantom_arrays(
                int(case.image.split(":", 1)[1]), case.meta.get("phantom_config"), case.meta.get("mask_sha1")
            )
        )
    if case.image.startswith("arcade:"):
        if arcade_root is None:
            raise ValueError(f"case {case.id} is an ARCADE case: pass arcade_root")
        from angionav.data.arcade import load_arcade_sample

        split, name = case.image.split(":", 1)[1].split("/")
        s = load_arcade_sample(arcade_root, split, name)
        return CaseInputs(s.image, s.mask, s.segment_map.astype(np.int64), case.spacing or (1.0, 1.0))
    base = Path(base_dir)
    image = _read_array(base / case.image)
    mask = None if case.mask is None else _read_array(base / case.mask) > 0.5
    labels = None if case.labels is None else np.asarray(_read_array(base / case.labels)).astype(np.int64)
    return CaseInputs(image, mask, labels, case.spacing or (1.0, 1.0))
