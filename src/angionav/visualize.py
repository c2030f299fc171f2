"""Overlay pictures of a planned route: mask outline, vessel graph, route, and the decisions at crossings.

Everything here is drawn with OpenCV on an upscaled copy of the image (at least ``min_side`` pixels on
the short side) so that lines and labels stay legible on small inputs. Coordinates are (row, col) in the
image's own pixels; colours are BGR.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

OUTLINE = (255, 200, 0)  # mask outline: light blue
GRAPH = (0, 200, 255)  # graph edges: amber
NODE = (0, 140, 255)  # key nodes: orange
ROUTE = (40, 40, 230)  # route: red
SOURCE = (60, 200, 60)  # source: green
TARGET = (230, 60, 230)  # target: magenta
VIA = (60, 200, 230)  # via points: amber
CONFIDENT = (80, 220, 80)  # crossing decided with confidence: green
UNCERTAIN = (0, 215, 255)  # crossing flagged for an operator: yellow
REFERENCE = (255, 255, 255)  # a known true route, when there is one: white dots
OFF_MASK = (255, 255, 0)  # route over a gap edge or a point extension (off the segmented vessel): cyan dashes


@dataclass
class DecisionMarker:
    """One decision point to label on the picture.

    Attributes:
        rc: (row, col) image pixels where the decision was taken.
        label: short text, e.g. "crossing: straight 0.91".
        uncertain: drawn in the warning colour (with a "?" unless the label already ends in "!") when True.
    """

    rc: tuple[float, float]
    label: str
    uncertain: bool = False


def _to_canvas(image: np.ndarray, min_side: int) -> tuple[np.ndarray, float]:
    """(H, W) float [0, 1] -> upscaled BGR uint8 canvas and the scale factor used."""
    h, w = image.shape
    scale = max(1.0, float(min_side) / min(h, w))
    grey = (np.clip(image, 0.0, 1.0) * 255).astype(np.uint8)
    big = cv2.resize(
        grey, (round(w * scale), round(h * scale)), interpolation=cv2.INTER_NEAREST if scale >= 2 else cv2.INTER_LINEAR
    )
    return cv2.cvtColor(big, cv2.COLOR_GRAY2BGR), scale


def _pts(rc: np.ndarray, scale: float) -> np.ndarray:
    """(K, 2) (row, col) image pixels -> (K, 1, 2) int32 (x, y) canvas points at pixel centres."""
    rc = np.asarray(rc, dtype=np.float64).reshape(-1, 2)
    xy = (rc[:, ::-1] + 0.5) * scale
    return np.round(xy).astype(np.int32).reshape(-1, 1, 2)


def _text(canvas: np.ndarray, text: str, xy: tuple[int, int], colour: tuple[int, int, int], size: float) -> None:
    """Text on a dark box so that it reads on bright and dark background alike (kept inside the canvas)."""
    h, w = canvas.shape[:2]
    (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, size, 1)
    x = int(np.clip(xy[0], 3, max(3, w - tw - 3)))
    y = int(np.clip(xy[1], th + 3, h - base - 3))
    box = canvas[y - th - 3 : y + base + 2, x - 3 : x + tw + 3]
    box[:] = (box * 0.35).astype(np.uint8)
    cv2.putText(canvas, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, size, colour, 1, cv2.LINE_AA)


def draw_overlay(
    image: np.ndarray,
    mask: np.ndarray | None,
    edge_paths: list[np.ndarray],
    node_rc: np.ndarray,
    route_rc: np.ndarray,
    source_rc: tuple[float, float],
    target_rc: tuple[float, float],
    markers: list[DecisionMarker] = (),
    title: str = "",
    min_side: int = 512,
    reference_rc: np.ndarray | None = None,
    off_mask: list[tuple[np.ndarray, str]] = (),
    via_rc: list[tuple[float, float]] = (),
) -> np.ndarray:
    """Draw the route picture.

    Args:
        image: (H, W) float in [0, 1], the angiogram.
        mask: (H, W) bool vessel mask (outlined), or None.
        edge_paths: graph edges as (K, 2) (row, col) pixel paths.
        node_rc: (N, 2) key node positions.
        route_rc: (K, 2) route pixels, source first.
        source_rc, target_rc: the user's points (row, col).
        markers: decisions to label (crossings, bifurcations on the route).
        title: one line written at the top left.
        min_side: the canvas is upscaled so that its short side is at least this many pixels.
        reference_rc: optional (K, 2) true route (e.g. a phantom's), drawn as white dots over the route.
        off_mask: (path (K, 2) (row, col), label) of each stretch of the route off the segmented vessel (a gap
            edge or a point extension), drawn as cyan dashes over the route and labelled.
        via_rc: the points the route was asked to pass (row, col), drawn like the source and target.
    Returns:
        (H', W', 3) uint8 BGR picture.
    """
    canvas, s = _to_canvas(image, min_side)
    lw = max(1, round(s / 2))
    if mask is not None and mask.any():
        big = cv2.resize(mask.astype(np.uint8), canvas.shape[1::-1], interpolation=cv2.INTER_NEAREST)
        contours, _ = cv2.findContours(big, cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
        cv2.drawContours(canvas, contours, -1, OUTLINE, 1, cv2.LINE_AA)
    for path in edge_paths:
        if len(path) > 1:
            cv2.polylines(canvas, [_pts(path, s)], False, GRAPH, 1, cv2.LINE_AA)
    for p in _pts(node_rc, s)[:, 0]:
        cv2.circle(canvas, tuple(int(v) for v in p), 2 + lw, NODE, -1, cv2.LINE_AA)
    if len(route_rc) > 1:
        cv2.polylines(canvas, [_pts(route_rc, s)], False, ROUTE, 2 + lw, cv2.LINE_AA)
        # Thin connectors show where the given points snapped onto the centreline.
        for rc, end, colour in ((source_rc, route_rc[0], SOURCE), (target_rc, route_rc[-1], TARGET)):
            a, b = _pts(rc, s)[0, 0], _pts(end, s)[0, 0]
            cv2.line(canvas, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), colour, 1, cv2.LINE_AA)
    if reference_rc is not None and len(reference_rc) > 1:
        pts = _pts(reference_rc, s)[:, 0].astype(np.float64)
        arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
        for x, y in pts[np.unique(arc // 7, return_index=True)[1]].astype(int):  # a dot every 7 canvas px
            cv2.circle(canvas, (int(x), int(y)), 1 + lw // 2, REFERENCE, -1, cv2.LINE_AA)
    font = 0.45 * max(1.0, canvas.shape[0] / 700)
    for path, label in off_mask:
        pts = _pts(path, s)[:, 0]
        for i in range(0, len(pts) - 1, 2):  # dashes: every other pixel step
            a, b = pts[i], pts[min(i + 2, len(pts) - 1)]
            if i % 4 == 0:
                cv2.line(canvas, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), OFF_MASK, 2 + lw, cv2.LINE_AA)
        mid = pts[len(pts) // 2]
        _text(canvas, label, (int(mid[0]) + 8, int(mid[1]) + 14), OFF_MASK, font)
    vias = [(rc, VIA, f"via {i + 1}") for i, rc in enumerate(via_rc)]
    for rc, colour, name in ((source_rc, SOURCE, "source"), (target_rc, TARGET, "target"), *vias):
        x, y = _pts(rc, s)[0, 0]
        cv2.circle(canvas, (int(x), int(y)), 6 + lw, colour, 2, cv2.LINE_AA)
        _text(canvas, name, (int(x) + 9 + lw, int(y) + 4), colour, font)
    for m in markers:
        x, y = (int(v) for v in _pts(m.rc, s)[0, 0])
        colour = UNCERTAIN if m.uncertain else CONFIDENT
        size = 7 + lw
        cv2.rectangle(canvas, (x - size, y - size), (x + size, y + size), colour, 2, cv2.LINE_AA)
        mark = " ?" if m.uncertain and not m.label.endswith("!") else ""
        _text(canvas, m.label + mark, (x + size + 3, y - size), colour, font)
    if title:
        _text(canvas, title, (6, 18), (255, 255, 255), font)
    return canvas


def save_png(picture: np.ndarray, path: str | Path) -> Path:
    """Write a BGR picture as PNG, creating the folder; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), picture):
        raise OSError(f"could not write {path}")
    return path
