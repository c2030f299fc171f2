"""What a planned route leaves on disk: the overlay PNG and the JSON record of a :class:`PipelineResult`."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from angionav.errors import ConfigError
from angionav.visualize import DecisionMarker, draw_overlay, save_png

if TYPE_CHECKING:
    from angionav.pipeline import PipelineResult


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
