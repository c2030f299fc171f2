"""A guidewire with a fixed-bend J-tip inside the phantom's 3D vessel tree.

Mechanics (deliberately simple, no finite elements):

- The wire lies on the vessel centrelines: its shape is the chain of vessels it has entered, from the ostium
  to the tip at arc length ``s`` (mm, 3D) in the last one. The robot's inputs are ``advance(mm)`` (negative:
  retract) and ``rotate(deg)``. Advancing moves the tip along its vessel; retracting pulls it back, out of a
  branch into its parent. The tip stops at a vessel's distal end and at the ostium.
- Tip slip: an advance or retraction of ``d`` moves the tip ``d (1 - u)``, u uniform in [0, tip_slip].
- Rotation: the robot turns the proximal end; the tip follows 1:1 except for a backlash dead band (the tip
  moves only once the input has turned more than half the band past it) and a small random twist per command.
- The J-tip: a bend of ``bend_deg`` against the shaft. Its rotation ``theta`` is measured about the shaft in a
  frame tied to the image: ``theta = 0`` bends the tip towards the left of the projected shaft direction (as
  seen on the monitor, rows down), 180 to the right, +-90 along the X-ray (straight on in 2D). The bent tip
  points along ``cos(b) T + sin(b) (cos(theta) N + sin(theta) B)`` with T the 3D shaft tangent, B the part of
  the ray through the tip perpendicular to T and N = T x B (in the detector plane).
- At a bifurcation (a centreline point where a child leaves, or the split at the end of the left main / RCA)
  the tip enters the candidate (the parent's continuation or a child) whose *projected* direction over the
  next ``lookahead_mm`` best matches the bent tip's projected direction. Apparent crossings are not junctions
  of the 3D tree: there the wire always stays in its own vessel, whatever its rotation.

Deterministic under ``seed``: every random draw comes from one ``numpy`` generator.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from angionav.data.phantom.projection import CArm
from angionav.data.phantom.types import PhantomSample, Vessel
from angionav.sim.config import WireConfig, from_dict


def carm_from_geometry(geometry: dict) -> CArm:
    """The C-arm pose a phantom sample was projected with (``sample.geometry``)."""
    keys = ("primary_deg", "secondary_deg", "source_detector_mm", "source_isocentre_mm", "detector_pixel_mm", "size")
    return CArm(**{k: geometry[k] for k in keys})


def make_vessel(
    vid: int,
    points_3d: np.ndarray,
    carm: CArm,
    parent: int | None = None,
    branch_index: int = -1,
    radius_mm: float | np.ndarray = 1.5,
    name: str | None = None,
) -> Vessel:
    """A :class:`Vessel` from 3D points (mm), projected by ``carm`` (for synthetic test trees)."""
    p = np.asarray(points_3d, dtype=np.float64)
    radius = np.broadcast_to(np.asarray(radius_mm, dtype=np.float64), (len(p),)).copy()
    rc, depth, px_per_mm = carm.project(p)
    return Vessel(
        id=vid,
        name=name or f"V{vid}",
        parent=parent,
        branch_index=branch_index,
        points_3d=p,
        radius_mm=radius,
        points_rc=rc,
        radius_px=radius * px_per_mm,
        depth_mm=depth,
    )


class SimTree:
    """The phantom's 3D tree as the simulator needs it: arc lengths, junctions, projection.

    Args:
        vessels: the tree (``PhantomSample.vessels`` or :func:`make_vessel` output); a child's first point is
            its parent's point ``branch_index``.
        carm: the C-arm that projects it.
    """

    def __init__(self, vessels: list[Vessel], carm: CArm) -> None:
        self.vessels, self.carm = vessels, carm
        self.arc = [
            np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(v.points_3d, axis=0), axis=1))]) for v in vessels
        ]
        self.children: dict[int, dict[int, list[int]]] = {v.id: {} for v in vessels}
        for v in vessels:
            if v.parent is not None:
                self.children[v.parent].setdefault(int(v.branch_index), []).append(v.id)
        self.roots = [v.id for v in vessels if v.parent is None]

    @classmethod
    def from_sample(cls, sample: PhantomSample) -> SimTree:
        return cls(sample.vessels, carm_from_geometry(sample.geometry))

    def length(self, vid: int) -> float:
        return float(self.arc[vid][-1])

    def point(self, vid: int, s: float) -> np.ndarray:
        """(3,) centreline point at arc length ``s`` (clamped to the vessel)."""
        a, p = self.arc[vid], self.vessels[vid].points_3d
        s = float(np.clip(s, 0.0, a[-1]))
        return np.array([np.interp(s, a, p[:, k]) for k in range(3)])

    def tangent(self, vid: int, s: float, reach_mm: float = 1.0) -> np.ndarray:
        """(3,) unit direction of travel at arc length ``s``."""
        a = self.point(vid, s - reach_mm)
        b = self.point(vid, s + reach_mm)
        d = b - a
        return d / (np.linalg.norm(d) + 1e-12)

    def project(self, points: np.ndarray) -> np.ndarray:
        """(N, 2) pixel (row, col) of (N, 3) points."""
        return self.carm.project(np.atleast_2d(points))[0]

    def direction_2d(self, origin_3d: np.ndarray, direction_3d: np.ndarray, step_mm: float = 0.5) -> np.ndarray:
        """(2,) unit projected direction of ``direction_3d`` at ``origin_3d`` (zero vector if along the ray)."""
        rc = self.project(np.stack([origin_3d, origin_3d + step_mm * direction_3d]))
        d = rc[1] - rc[0]
        n = np.linalg.norm(d)
        return d / n if n > 1e-9 else np.zeros(2)

    def junctions(self, vid: int) -> list[int]:
        """Point indices of ``vid`` where a child leaves, proximal first."""
        return sorted(self.children[vid])

    def candidates(self, vid: int, index: int) -> list[tuple[int, float]]:
        """Where a tip at junction ``index`` of ``vid`` may go: (vessel, arc length it enters at)."""
        out = [(c, 0.0) for c in self.children[vid].get(index, [])]
        if index < len(self.vessels[vid].points_3d) - 1:
            out.insert(0, (vid, float(self.arc[vid][index])))
        return out

    def bend_direction(self, vid: int, s: float, theta_deg: float, bend_deg: float) -> np.ndarray:
        """(3,) unit direction of the bent tip at ``s`` on ``vid`` for rotation ``theta_deg`` (see module doc)."""
        t = self.tangent(vid, s)
        p = self.point(vid, s)
        ray = p - self.carm.source
        ray /= np.linalg.norm(ray)
        b = ray - (ray @ t) * t
        if np.linalg.norm(b) < 1e-9:  # shaft along the ray: any perpendicular
            b = np.cross(t, [1.0, 0.0, 0.0]) if abs(t[0]) < 0.9 else np.cross(t, [0.0, 1.0, 0.0])
        b /= np.linalg.norm(b)
        n = np.cross(t, b)
        t2, n2 = self.direction_2d(p, t), self.direction_2d(p, n)
        if float(n2 @ np.array([-t2[1], t2[0]])) < 0:  # N must point to the left of the projected shaft
            n = -n
        th, be = np.deg2rad(theta_deg), np.deg2rad(bend_deg)
        d = np.cos(be) * t + np.sin(be) * (np.cos(th) * n + np.sin(th) * b)
        return d / np.linalg.norm(d)

    def choose(self, vid: int, index: int, theta_deg: float, bend_deg: float, lookahead_mm: float) -> tuple[int, float]:
        """The candidate the J-tip enters at junction ``index`` of ``vid`` (see module doc)."""
        options = self.candidates(vid, index)
        if len(options) == 1:
            return options[0]
        s = float(self.arc[vid][index])
        origin = self.point(vid, s)
        tip = self.direction_2d(origin, self.bend_direction(vid, s, theta_deg, bend_deg))
        best, best_cos = options[0], -np.inf
        o_rc = self.project(origin)[0]
        for cand, s0 in options:
            d = self.project(self.point(cand, s0 + lookahead_mm))[0] - o_rc
            cos = float(d @ tip / (np.linalg.norm(d) + 1e-12))
            if cos > best_cos:
                best, best_cos = (cand, s0), cos
        return best


@dataclass
class WireEvent:
    """Something the wire did: ``kind`` "enter" (a child) or "exit" (back into the parent), at time ``t``."""

    kind: str
    vessel: int
    t: float


@dataclass
class Guidewire:
    """The simulated wire in a :class:`SimTree`. Use :meth:`create`.

    Attributes:
        chain: vessel ids the wire lies in, root first; s: tip arc length (mm) in ``chain[-1]``.
        theta_deg: the tip's rotation; input_deg: the rotation applied at the proximal end.
        events: entries into and exits from branches; t: simulated time (set by the caller).
        stalled: the last advance was stopped by a distal end (or the ostium for a retraction).
    """

    tree: SimTree
    cfg: WireConfig
    rng: np.random.Generator
    chain: list[int]
    s: float
    theta_deg: float
    input_deg: float
    events: list[WireEvent] = field(default_factory=list)
    t: float = 0.0
    stalled: bool = False

    @classmethod
    def create(
        cls, tree: SimTree, cfg: WireConfig | dict | None = None, seed: int = 0, root: int | None = None
    ) -> Guidewire:
        cfg = from_dict(WireConfig, cfg, "sim")
        root = tree.roots[0] if root is None else root
        theta = float(cfg.initial_rotation_deg)
        wire = cls(tree, cfg, np.random.default_rng(seed), [root], 0.0, theta, theta)
        wire._move(cfg.start_mm)
        return wire

    @property
    def vessel(self) -> int:
        return self.chain[-1]

    def tip_3d(self) -> np.ndarray:
        return self.tree.point(self.vessel, self.s)

    def tip_rc(self) -> np.ndarray:
        return self.tree.project(self.tip_3d())[0]

    def rotate(self, deg: float) -> None:
        """Turn the proximal end by ``deg``; the tip follows through the backlash band, with a random twist."""
        if deg == 0:
            return
        self.input_deg += float(deg)
        if self.cfg.rotation_noise_deg > 0:
            self.input_deg += float(self.rng.normal(0.0, self.cfg.rotation_noise_deg))
        half = self.cfg.rotation_backlash_deg / 2.0
        gap = self.input_deg - self.theta_deg
        if gap > half:
            self.theta_deg = self.input_deg - half
        elif gap < -half:
            self.theta_deg = self.input_deg + half

    def advance(self, mm: float) -> None:
        """Push (``mm`` > 0) or pull (< 0) the wire; slip shortens the move."""
        if mm == 0:
            return
        if self.cfg.tip_slip > 0:
            mm *= 1.0 - float(self.rng.uniform(0.0, self.cfg.tip_slip))
        self._move(mm)

    def _move(self, mm: float) -> None:
        tree, cfg = self.tree, self.cfg
        self.stalled = False
        remaining = float(mm)
        while remaining > 1e-9:  # forward
            vid, arc = self.vessel, tree.arc[self.vessel]
            ahead = [k for k in tree.junctions(vid) if self.s < arc[k] <= self.s + remaining]
            if not ahead:
                end = float(arc[-1])
                if self.s + remaining > end:
                    self.s, self.stalled = end, True
                else:
                    self.s += remaining
                return
            k = ahead[0]
            remaining -= float(arc[k]) - self.s
            nxt, s0 = tree.choose(vid, k, self.theta_deg, cfg.bend_deg, cfg.lookahead_mm)
            if nxt == vid:
                self.s = float(arc[k]) + 1e-6  # past the junction, still in its own vessel
                remaining -= 1e-6
            else:
                self.chain.append(nxt)
                self.s = s0
                self.events.append(WireEvent("enter", nxt, self.t))
        while remaining < -1e-9:  # backward
            if self.s + remaining >= 0.0:
                self.s += remaining
                return
            remaining += self.s
            if len(self.chain) == 1:
                self.s, self.stalled = 0.0, True
                return
            child = self.chain.pop()
            self.events.append(WireEvent("exit", child, self.t))
            self.s = float(tree.arc[self.vessel][tree.vessels[child].branch_index]) - 1e-6

    def polyline_3d(self) -> np.ndarray:
        """(K, 3) the wire from the ostium to the tip along its chain."""
        parts = []
        tree = self.tree
        for i, vid in enumerate(self.chain):
            v = tree.vessels[vid]
            if i + 1 < len(self.chain):
                end_s = float(tree.arc[vid][tree.vessels[self.chain[i + 1]].branch_index])
            else:
                end_s = self.s
            keep = tree.arc[vid] < end_s
            pts = v.points_3d[keep]
            if i > 0:
                pts = pts[1:]  # the child's first point is the parent's branch point
            parts.append(pts)
            parts.append(tree.point(vid, end_s)[None])
        out = np.concatenate(parts)
        step = np.linalg.norm(np.diff(out, axis=0), axis=1)
        return out[np.concatenate([[True], step > 1e-6])]

    def inserted_mm(self) -> float:
        """Wire length inside the tree (ostium to tip)."""
        p = self.polyline_3d()
        return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) > 1 else 0.0
