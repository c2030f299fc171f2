"""Re-anchor a skeleton route's junctions to where the vessel mask splits, with branch directions from the lumens.

A planner's junction is a skeleton node: where two tubes leave one another at a small angle, the mask is one
merged blob for a while and its skeleton splits only where the blob does, several px (up to ~30 px on the
phantom, 256 px frames) past the branch point the wire meets; the skeleton's directions there are those of the
blob's medial axis, not of the two vessels. The controller aiming at the skeleton node starts too late (the
wire has already chosen its branch) and with the wrong turn.

:func:`anchor_junctions` moves each junction back along the route to where the mask stops being one tube:

- the lumen's width across the route (:func:`lumen_widths`: from each route point, along its normal, to the
  mask's edge on either side) is, upstream of a branch point, the single tube's; from the branch point to the
  skeleton's junction it grows as the two tubes part. :func:`find_split` walks back from the widest point
  just before the skeleton junction while the (smoothed) width keeps falling (it stops where the width rises
  again by ``rise_px``: the tube before, another merge upstream, or ``back_px``), and puts the split at the
  last point before the junction within ``tol_px`` of the lowest width on that walk;
- the branch directions are those from the split to the mask's lumens on a circle around it: with
  ``mask_others`` (:func:`mask_branches`) the smallest circle on which a run of mask pixels other than the
  route's own (behind and ahead) shows, every such run being a branch not taken; otherwise, or where none
  shows up to the skeleton junction, :func:`lumen_directions`: the smallest circle on which the route and
  each of the graph's other edges at the skeleton node cross separate runs. Each direction points to its
  run's centre;
- the controller (``Controller.create(..., mask=...)``) aims from ``approach_px`` before the split and holds
  that aim up to the skeleton node, where the tubes stop being merged.

Only what a robot has: the route, the junctions and their other branches (the planner's graph) and the vessel
mask the route was planned on; no 3D truth.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from angionav.sim.polyline import densify

STEP_PX = 0.5  # the route's resampling (as the controller's)


@dataclass
class AnchorSettings:
    """See the module doc; pixels at the mask's resolution."""

    back_px: float = 50.0
    smooth_px: float = 1.0
    rise_px: float = 2.0
    peak_px: float = 6.0
    tol_px: float = 1.0
    tangent_px: float = 2.0
    min_radius_px: float = 4.0
    max_radius_px: float = 40.0
    max_width_px: float = 30.0
    mask_others: bool = True


DEFAULT_SETTINGS = AnchorSettings()


@dataclass
class AnchoredJunction:
    """One junction: ``rc`` the split (on the route), ``skeleton_rc`` where the planner put it, ``s_px`` /
    ``skeleton_s_px`` their arc positions on the route, ``out_rc`` a point in the route's lumen beyond the split
    and ``others_rc`` one in each other branch's lumen (None / missing where no separate lumen was found)."""

    rc: np.ndarray
    skeleton_rc: np.ndarray
    s_px: float
    skeleton_s_px: float
    out_rc: np.ndarray | None = None
    others_rc: list = field(default_factory=list)
    from_mask: bool = False  # others_rc are every other lumen on the circle, not the graph's branches
    others_poly: list = field(default_factory=list)  # the graph's other branches (polylines from the skeleton node)


def _inside(mask: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Mask value at the nearest pixel of (..., 2) points; False outside the image."""
    h, w = mask.shape
    r = np.rint(pts[..., 0]).astype(np.int64)
    c = np.rint(pts[..., 1]).astype(np.int64)
    ok = (r >= 0) & (r < h) & (c >= 0) & (c < w)
    out = np.zeros(r.shape, dtype=bool)
    out[ok] = mask[r[ok], c[ok]]
    return out


def route_normals(route: np.ndarray, tangent_px: float = 2.0) -> np.ndarray:
    """(K, 2) unit normals (left of travel) of a route sampled every ``STEP_PX``."""
    k = max(int(round(tangent_px / STEP_PX)), 1)
    idx = np.arange(len(route))
    d = route[np.minimum(idx + k, len(route) - 1)] - route[np.maximum(idx - k, 0)]
    d /= np.linalg.norm(d, axis=1, keepdims=True) + 1e-12
    return np.stack([-d[:, 1], d[:, 0]], axis=1)


def lumen_widths(mask: np.ndarray, route: np.ndarray, tangent_px: float = 2.0, max_px: float = 30.0) -> np.ndarray:
    """(K,) width (px) of the mask across the route at each point: from the point along its normal to the
    first background sample on either side (0.25 px steps, up to ``max_px`` a side); 0 off the mask."""
    n = route_normals(route, tangent_px)
    t = np.arange(0.25, max_px + 1e-9, 0.25)
    widths = np.zeros(len(route))
    on = _inside(mask, route)
    for sign in (1.0, -1.0):
        pts = route[:, None, :] + sign * t[None, :, None] * n[:, None, :]
        inside = _inside(mask, pts)
        first_out = np.argmin(inside, axis=1)  # first False (0 if the first sample is already outside)
        all_in = inside.all(axis=1)
        reach = np.where(all_in, max_px, t[first_out] - 0.25)
        widths += np.where(on, reach, 0.0)
    return np.where(on, widths, 0.0)


def _runs(inside: np.ndarray) -> np.ndarray:
    """Run labels (-1 outside) of a circular boolean sequence."""
    lab = -np.ones(len(inside), dtype=np.int64)
    if not inside.any():
        return lab
    if inside.all():
        return np.zeros(len(inside), dtype=np.int64)
    start = int(np.argmin(inside))  # begin at a background sample so no run wraps
    cur = -1
    prev = False
    for k in range(len(inside)):
        i = (start + k) % len(inside)
        if inside[i] and not prev:
            cur += 1
        if inside[i]:
            lab[i] = cur
        prev = bool(inside[i])
    return lab


def _first_beyond(path: np.ndarray, centre: np.ndarray, radius: float) -> np.ndarray | None:
    d = np.linalg.norm(path - centre, axis=1)
    k = np.flatnonzero(d >= radius)
    return None if len(k) == 0 else path[k[0]]


def _run_at(lab: np.ndarray, angles: np.ndarray, point: np.ndarray, centre: np.ndarray, slack: int) -> int:
    a = np.arctan2(point[0] - centre[0], point[1] - centre[1])
    i = int(np.argmin(np.abs(np.angle(np.exp(1j * (angles - a))))))
    for k in range(slack + 1):  # the polyline may cross the circle a sample outside the mask
        for j in (i - k, i + k):
            if lab[j % len(lab)] >= 0:
                return int(lab[j % len(lab)])
    return -1


def _run_centre(lab: np.ndarray, angles: np.ndarray, run: int) -> float:
    a = angles[lab == run]
    return float(np.angle(np.mean(np.exp(1j * a))))


def lumen_directions(
    mask: np.ndarray,
    centre: np.ndarray,
    route_ahead: np.ndarray,
    others: list[np.ndarray],
    min_radius_px: float = 4.0,
    max_radius_px: float = 40.0,
) -> tuple[np.ndarray | None, list[np.ndarray | None]]:
    """Points in the route's lumen and in each other branch's lumen, on the smallest circle around ``centre``
    where the two cross it in separate runs of mask pixels (see the module doc); None where none up to
    ``max_radius_px`` does. ``route_ahead``: the route from ``centre`` on; ``others``: each other branch's path
    from ``centre`` (the route up to the skeleton junction, then the branch)."""
    route_pt, other_pts = None, [None] * len(others)
    pending = set(range(len(others)))
    for radius in np.arange(min_radius_px, max_radius_px + 1e-9, 1.0):
        if not pending:
            break
        lab, angles = _circle(mask, centre, radius)
        p = _first_beyond(route_ahead, centre, radius)
        if p is None:
            break
        r_run = _run_at(lab, angles, p, centre, slack=4)
        if r_run < 0:
            continue
        for k in sorted(pending):
            q = _first_beyond(others[k], centre, radius)
            if q is None:
                pending.discard(k)
                continue
            o_run = _run_at(lab, angles, q, centre, slack=4)
            if o_run < 0 or o_run == r_run:
                continue
            other_pts[k] = _on_circle(centre, radius, _run_centre(lab, angles, o_run))
            if route_pt is None:
                route_pt = _on_circle(centre, radius, _run_centre(lab, angles, r_run))
            pending.discard(k)
    return route_pt, other_pts


def _circle(mask: np.ndarray, centre: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """(run labels, angles) of the mask sampled every 0.5 px on a circle around ``centre``."""
    n = max(int(np.ceil(2 * np.pi * radius / 0.5)), 16)
    angles = np.linspace(-np.pi, np.pi, n, endpoint=False)
    circle = centre + radius * np.stack([np.sin(angles), np.cos(angles)], axis=1)
    return _runs(_inside(mask, circle)), angles


def _on_circle(centre: np.ndarray, radius: float, angle: float) -> np.ndarray:
    return centre + radius * np.array([np.sin(angle), np.cos(angle)])


def mask_branches(mask: np.ndarray, route: np.ndarray, i_s: int, i_j: int, s: AnchorSettings):
    """(route point, [other branch points]) from the mask alone: on the smallest circle around the split
    (route index ``i_s``) where a run of mask pixels other than the incoming route's and the outgoing route's
    appears (up to ``min_radius_px`` past the skeleton junction ``i_j``), each run's centre; None where none
    does. Unlike the graph's other edges at a skeleton node, this sees every lumen leaving the split."""
    centre = route[i_s]
    back = route[: i_s + 1][::-1]
    k = min(int(round(4.0 / STEP_PX)), i_s)
    d_in = route[i_s] - route[i_s - k] if k > 0 else route[min(i_s + 1, len(route) - 1)] - route[i_s]
    d_in = d_in / (np.linalg.norm(d_in) + 1e-12)
    reach = max(float(np.linalg.norm(route[i_j] - centre)) + s.min_radius_px, s.min_radius_px)
    for radius in np.arange(s.min_radius_px, reach + 1e-9, 1.0):
        lab, angles = _circle(mask, centre, radius)
        ahead = _first_beyond(route[i_s:], centre, radius)
        if ahead is None:
            return None
        r_run = _run_at(lab, angles, ahead, centre, slack=4)
        behind = _first_beyond(back, centre, radius)
        behind = centre - radius * d_in if behind is None else behind  # the route's start: the ostium behind
        in_run = _run_at(lab, angles, behind, centre, slack=4)
        extra = [r for r in range(int(lab.max()) + 1) if r not in (r_run, in_run)]
        if r_run >= 0 and extra:
            route_pt = _on_circle(centre, radius, _run_centre(lab, angles, r_run))
            return route_pt, [_on_circle(centre, radius, _run_centre(lab, angles, r)) for r in extra]
    return None


def find_split(widths: np.ndarray, i_junction: int, settings: AnchorSettings) -> int:
    """Route index of the split for a skeleton junction at ``i_junction`` (see the module doc): walking back
    from the junction the (smoothed) width falls while the two tubes are still merged; the walk stops where it
    rises again by more than ``rise_px`` above its lowest value (another merge upstream, or ``back_px``), and
    the split is the last point before the junction within ``tol_px`` of that lowest value."""
    lo = max(i_junction - int(round(settings.back_px / STEP_PX)), 0)
    k = max(int(round(settings.smooth_px / STEP_PX)), 0)
    w = np.asarray(widths, dtype=np.float64)
    smooth = np.array([np.median(w[max(i - k, 0) : i + k + 1]) for i in range(len(w))])
    # the skeleton node itself sits where the blob is widest: walk back from the widest point just before it
    near_lo = max(i_junction - int(round(settings.peak_px / STEP_PX)), lo)
    start = near_lo + int(np.argmax(smooth[near_lo : i_junction + 1]))
    low, stop = np.inf, lo
    for i in range(start, lo - 1, -1):
        if smooth[i] <= 0:
            stop = i + 1
            break
        if smooth[i] > low + settings.rise_px:
            stop = i + 1
            break
        low = min(low, smooth[i])
    if not np.isfinite(low) or stop > start:
        return i_junction
    span = smooth[stop : start + 1]
    near = np.flatnonzero(span <= low + settings.tol_px)
    return stop + int(near[-1]) if len(near) else i_junction


def anchor_junctions(
    route_rc: np.ndarray,
    junction_rcs: list,
    junction_others: list,
    mask: np.ndarray,
    settings: AnchorSettings | None = None,
) -> list[AnchoredJunction]:
    """Each of ``junction_rcs`` (with its other branches, (K, 2) polylines leaving it) moved back to where the
    mask splits, with points in the lumens beyond (see the module doc). Pixels of ``mask``'s grid."""
    s = settings or DEFAULT_SETTINGS
    route = densify(np.asarray(route_rc, dtype=np.float64), STEP_PX)
    mask = np.asarray(mask, dtype=bool)
    widths = lumen_widths(mask, route, s.tangent_px, s.max_width_px)
    out = []
    for rc, others in zip(junction_rcs, junction_others):
        rc = np.asarray(rc, dtype=np.float64)
        i_j = int(np.argmin(np.linalg.norm(route - rc, axis=1)))
        i_s = find_split(widths, i_j, s)
        centre = route[i_s]
        paths = [np.concatenate([route[i_s : i_j + 1], densify(np.asarray(o, np.float64), STEP_PX)]) for o in others]
        route_pt, other_pts = lumen_directions(mask, centre, route[i_s:], paths, s.min_radius_px, s.max_radius_px)
        from_mask = False
        if s.mask_others:
            found = mask_branches(mask, route, i_s, i_j, s)
            if found is not None:
                (route_pt, other_pts), from_mask = found, True
        out.append(
            AnchoredJunction(
                centre.copy(),
                route[i_j].copy(),
                i_s * STEP_PX,
                i_j * STEP_PX,
                route_pt,
                other_pts,
                from_mask,
                list(others),
            )
        )
    return out


def controller_inputs(anchored: list[AnchoredJunction]) -> tuple[list, list, list, list]:
    """(junction rcs, other branches, route out-points, hold points) for ``Controller.create``: each junction at
    its split, each other branch a segment from the split to its lumen point (the skeleton polyline where none
    was found), the route's direction towards its lumen point (None: the route's own direction), and the
    skeleton junction, up to which the tubes are merged and the aim is held."""
    rcs, others, outs, holds = [], [], [], []
    for a in anchored:
        polys = a.others_poly
        rcs.append(a.rc)
        outs.append(a.out_rc)
        holds.append(a.skeleton_rc)
        if a.from_mask:
            others.append([np.stack([a.rc, pt]) for pt in a.others_rc])
        else:
            others.append([poly if pt is None else np.stack([a.rc, pt]) for poly, pt in zip(polys, a.others_rc)])
    return rcs, others, outs, holds
