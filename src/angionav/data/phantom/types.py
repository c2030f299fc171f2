"""Ground truth of one phantom image: what the C-arm saw, and what is really there in 3D.

Pixel coordinates are (row, col); 3D points are millimetres in the patient frame; depth is the
distance from the X-ray source along the ray (larger = farther from the source).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Vessel:
    """One vessel of the 3D tree, from where it leaves its parent to its distal end.

    Attributes:
        id: vessel id (>= 0), the value used in ``PhantomSample.vessel_id``.
        name: anatomical name ("LM", "LAD", "D1", "LCX", "OM1", "RCA", ...).
        parent: parent vessel id, or None for a tree root (left main, RCA) that starts at the ostium.
        branch_index: index into the parent's points where this vessel leaves it (-1 for roots).
        points_3d: (K, 3) centreline in mm; radius_mm: (K,).
        points_rc: (K, 2) float projected centreline in pixels; radius_px: (K,) projected radius.
        depth_mm: (K,) distance from the source to each centreline point.
    """

    id: int
    name: str
    parent: int | None
    branch_index: int
    points_3d: np.ndarray
    radius_mm: np.ndarray
    points_rc: np.ndarray
    radius_px: np.ndarray
    depth_mm: np.ndarray


@dataclass
class Bifurcation:
    """A true branching: ``child`` leaves ``parent`` at pixel ``rc``."""

    rc: np.ndarray
    parent: int
    child: int


@dataclass
class Crossing:
    """An apparent crossing: vessels ``a`` and ``b`` (not parent and child) overlap in 2D at ``rc``,
    ``depth_separation_mm`` apart along the ray.

    "Not parent and child" is read as "not meeting in 3D there": the phantom drops 2D overlaps whose
    3D centrelines touch (a branch point, or siblings leaving the same point) and keeps a parent/child
    overlap far from their branch point, which looks like a junction in 2D just the same.

    Added attributes: ``index_a`` / ``index_b`` are the centreline point indices of ``a`` and ``b`` nearest
    ``rc``; ``angle_deg`` is the angle between their projected centrelines there (0-90 deg);
    ``area_px`` is the number of pixels the two projected tubes share.
    """

    rc: np.ndarray
    a: int
    b: int
    depth_separation_mm: float
    index_a: int = -1
    index_b: int = -1
    angle_deg: float = float("nan")
    area_px: int = 0


@dataclass
class TrueRoute:
    """The anatomical route from the ostium to the distal end of ``target`` vessel.

    Attributes:
        target: vessel id of the distal end.
        vessels: vessel ids along the route, root first.
        path_rc: (K, 2) float projected centreline of the whole route, ostium first.
        crossings: indices into ``PhantomSample.crossings`` that the route passes.
    """

    target: int
    vessels: list[int]
    path_rc: np.ndarray
    crossings: list[int] = field(default_factory=list)


@dataclass
class PhantomSample:
    """One generated angiogram with its full ground truth.

    Attributes:
        image: (H, W) float32 in [0, 1], vessels dark on a brighter background (as in DSA/ARCADE).
        mask: (H, W) bool vessel mask.
        vessel_id: (H, W) int16, -1 background, else the id of the vessel nearest the source at the pixel.
        vessels, bifurcations, crossings, routes: see the classes above.
        spacing: (s_row, s_col) mm per pixel at the detector, scaled to the isocentre.
        geometry: C-arm parameters used (angles in degrees, distances in mm), and the seed.
    """

    image: np.ndarray
    mask: np.ndarray
    vessel_id: np.ndarray
    vessels: list[Vessel]
    bifurcations: list[Bifurcation]
    crossings: list[Crossing]
    routes: list[TrueRoute]
    spacing: tuple[float, float]
    geometry: dict
