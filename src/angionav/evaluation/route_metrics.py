"""Route metrics that judge topology: is a planned route a walk along the true route's vessel chain?

Pure functions on route pixels, the true route (its chain of vessels with projected centrelines and radii)
and, for the per-junction measures, the vessel graph's junction clusters. Definitions (the README repeats them):

* **Chain**: the true route's vessels, root first (phantom: the 3D tree's vessels, each with its whole projected
  centreline and projected radius r; ARCADE / user cases: the true-route polyline cut into its runs of one
  label, with r from the mask's distance transform). Consecutive chain vessels meet at a *branch point*, an
  arc position on the parent's centreline.
* **Topological path success**: the route (resampled every 2 px of arc) can be explained as a walk along the
  chain: every route point is assigned to a chain vessel and a position on its centreline such that

  - the point lies within ``r + COVER_MARGIN_PX`` (4 px) of its assigned centreline point (r: the vessel's
    projected radius there);
  - the vessel index never decreases (a return from a child into its parent fails), and the position along a
    vessel moves forward by at most ``FORWARD_PER_STEP`` (2) px of centreline arc per px of route (the route is walked in steps of at most 2 px) and
    backward by at most ``BACKWARD_PER_STEP`` (0.25) px (a shortcut through a loop of the chain, a U-turn or
    a jump across a self-overlap fails);
  - a switch from chain vessel i to i + 1 happens only while the position on i is within ``w = 2 r + 10`` px of
    arc of the real branch point (r: the parent's radius there) and the position on i + 1 within ``w`` of
    the child's start;
  - the first point is on the root within ``w`` of its start, and the last point is on the last chain vessel
    and within ``REACH_TOL_PX`` (5 px) of the target.

  Graph routes are judged with their ends joined to the given source and target (:func:`join_ends`, a straight
  join kept only where it runs inside the mask): a skeleton stops about a radius short of a vessel's end.

  A wrong turn at a crossing (onto a vessel not in the chain, or onto a chain vessel away from its branch
  point) cannot be explained, nor can a straight line that leaves the lumen.
* **Vessel walk** (phantom cases, a secondary measure): the route is a topological success, by the same rules,
  along *some* chain of the 3D tree from the true route's root to a vessel whose projected centreline passes
  within r + 4 + 5 px of the target: it follows real vessels, switching only at real branch points, to the target
  pixel, along the vessel meant or along another one that reaches the same pixel in 2D (where the target lies on
  two vessels, the point alone does not say which is meant). A route that jumps between vessels where they only
  overlap, which a guidewire cannot follow, fails it as it fails topological success.
* **Two-sided arrival**: the last route point is within 5 px of the target, at least 90 % of the route's arc
  length lies within ``max(2 px, r)`` of the true route (precision) and at least 90 % of the true route's arc
  length lies within ``max(2 px, r)`` of the route (recall); r is the true route's local radius.
* **Junction transition** (per junction cluster on the true route): a cluster is a disk (the centre and extent of a
  graph junction group: its nodes and bridges, plus the local radius). The true route passes it when it comes
  within the disk; the planned route's transition there is correct when the route passes the disk and the last
  ``ARM_PX`` (12) px before entering it lie within ``r + 4`` of the true route *before* the cluster, and the
  first ``ARM_PX`` px after leaving it within ``r + 4`` of the true route *after* it (the entry and exit arms
  are the true route's; a route that starts or ends inside the disk is judged on the side it has).
  Transition accuracy = correct / clusters the true route passes.
* **Cluster configuration** (of a scorer): a cluster is configured correctly when every pair of its arms is
  predicted as the truth says (continue or not, at probability 0.5). Configuration accuracy = correct
  clusters / clusters.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import distance_transform_edt
from scipy.spatial import cKDTree

from angionav.planning.metrics import length_weights
from angionav.planning.phantom_truth import route_radius

COVER_MARGIN_PX = 4.0
SWITCH_MARGIN_PX = 10.0
REACH_TOL_PX = 5.0
FORWARD_PER_STEP = 2.0
BACKWARD_PER_STEP = 0.25
ARRIVAL_MIN_FRACTION = 0.9
ARRIVAL_MIN_TOL_PX = 2.0
ARM_PX = 12.0
_CENTRELINE_STEP_PX = 1.0
_WALK_STEP_PX = 2.0  # route points for the walk are at most this far apart


def densify(polyline_rc: np.ndarray, step_px: float = 1.0) -> np.ndarray:
    """(M, 2) float points along a (K, 2) polyline at most ``step_px`` apart, vertices included."""
    from angionav.planning.metrics import densify as _densify  # one implementation (vectorised)

    pts = np.asarray(polyline_rc, dtype=np.float64).reshape(-1, 2)
    if len(pts) < 2:
        return pts.copy()
    return _densify(pts, step_px)


def resample(polyline_rc: np.ndarray, step_px: float) -> np.ndarray:
    """(M, 2) points at equal arc-length spacing (at most ``step_px``) along a polyline, both ends included."""
    pts = np.asarray(polyline_rc, dtype=np.float64).reshape(-1, 2)
    s = arc_length(pts)
    if len(pts) < 2 or s[-1] == 0:
        return pts[:1].copy()
    n = max(int(np.ceil(s[-1] / step_px)), 1)
    t = np.linspace(0.0, s[-1], n + 1)
    return np.stack([np.interp(t, s, pts[:, 0]), np.interp(t, s, pts[:, 1])], axis=1)


def arc_length(polyline_rc: np.ndarray) -> np.ndarray:
    """(K,) cumulative arc length (px) along a polyline, starting at 0."""
    pts = np.asarray(polyline_rc, dtype=np.float64).reshape(-1, 2)
    if len(pts) == 0:
        return np.zeros(0)
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])


def _densify_with(values: np.ndarray, polyline_rc: np.ndarray, step_px: float) -> tuple[np.ndarray, np.ndarray]:
    """Densified polyline and ``values`` (K,) interpolated linearly along its arc length."""
    pts = np.asarray(polyline_rc, dtype=np.float64).reshape(-1, 2)
    dense = densify(pts, step_px)
    s_orig, s_dense = arc_length(pts), arc_length(dense)
    if len(pts) < 2 or s_orig[-1] == 0:
        return dense, np.full(len(dense), float(np.asarray(values).reshape(-1)[0]))
    return dense, np.interp(s_dense, s_orig, np.asarray(values, dtype=np.float64))


@dataclass
class ChainVessel:
    """One vessel of a true route's chain.

    Attributes:
        label: vessel id (phantom) or segment label.
        points_rc: (K, 2) float projected centreline, from where it leaves its parent (densified to 0.5 px).
        radius_px: (K,) projected radius. arc: (K,) cumulative arc length (px).
        branch_arc: arc position (px) where the next chain vessel leaves (None for the last vessel).
    """

    label: int
    points_rc: np.ndarray
    radius_px: np.ndarray
    arc: np.ndarray
    branch_arc: float | None = None

    @classmethod
    def from_polyline(
        cls, label: int, points_rc: np.ndarray, radius_px, branch_arc: float | None = None
    ) -> ChainVessel:
        radius = np.broadcast_to(np.asarray(radius_px, dtype=np.float64), (len(np.asarray(points_rc)),))
        pts, rad = _densify_with(radius, points_rc, _CENTRELINE_STEP_PX)
        return cls(int(label), pts, rad, arc_length(pts), branch_arc)

    def radius_at(self, arc_px: float) -> float:
        return float(np.interp(arc_px, self.arc, self.radius_px))

    def switch_window(self) -> float:
        """w = 2 r + 10 px at the branch point (at the start for the last vessel)."""
        at = self.branch_arc if self.branch_arc is not None else 0.0
        return 2.0 * self.radius_at(at) + SWITCH_MARGIN_PX


@dataclass
class RouteTruth:
    """What a route is judged against: the chain, the target and the true route polyline with its radius.

    Attributes:
        chain: chain vessels, root first. target_rc: (2,) float.
        path_rc: (K, 2) true route polyline (densified to 0.5 px). radius_px: (K,) its local radius.
    """

    chain: list[ChainVessel]
    target_rc: np.ndarray
    path_rc: np.ndarray
    radius_px: np.ndarray
    _tree: cKDTree | None = field(default=None, repr=False)

    @property
    def tree(self) -> cKDTree:
        if self._tree is None:
            self._tree = cKDTree(self.path_rc)
        return self._tree

    @property
    def path_arc(self) -> np.ndarray:
        return arc_length(self.path_rc)


def phantom_chain(sample, vessel_ids: Sequence[int]) -> list[ChainVessel]:
    """The chain of phantom vessels ``vessel_ids`` (root first, each the parent of the next): each with its whole
    projected centreline and projected radius, and the arc where the next one leaves it."""
    vessels = sample.vessels
    chain = []
    for i, vid in enumerate(vessel_ids):
        v = vessels[vid]
        chain.append(ChainVessel.from_polyline(vid, v.points_rc, v.radius_px, None))
        if i + 1 < len(vessel_ids):  # arc on the densified polyline equals arc on the original (vertices kept)
            chain[-1].branch_arc = float(arc_length(v.points_rc)[vessels[vessel_ids[i + 1]].branch_index])
    return chain


def truth_from_phantom(sample, route) -> RouteTruth:
    """RouteTruth of a phantom ``TrueRoute`` of ``sample`` (a PhantomSample): each chain vessel with its whole
    projected centreline (a child's first point is its parent's branch point) and projected radius."""
    chain = phantom_chain(sample, list(route.vessels))
    # The true route polyline is the concatenation of the used portions; its radius from the same vessels.
    radius = route_radius(sample, route)
    path = np.asarray(route.path_rc, dtype=np.float64)
    dense, dense_r = _densify_with(radius, path, _CENTRELINE_STEP_PX)
    return RouteTruth(chain, np.asarray(path[-1], dtype=np.float64), dense, dense_r)


def phantom_truth(case, sample) -> RouteTruth:
    """The RouteTruth of a phantom case: the sample's true route whose vessels are the case's ``route_labels``."""
    for route in sample.routes:
        if list(route.vessels) == list(case.route_labels):
            return truth_from_phantom(sample, route)
    raise ValueError(f"case {case.id}: no true route with vessels {case.route_labels} in {case.image}")


def point_chains(sample, root: int, target_rc) -> list[list[ChainVessel]]:
    """Every chain of the phantom's tree that a route from ``root``'s start to the pixel ``target_rc`` could walk
    along: root -> ... -> v for each vessel v of the root's tree whose projected centreline passes within
    r + ``COVER_MARGIN_PX`` + ``REACH_TOL_PX`` of the point (where a walk along v can end within the reach
    tolerance). One chain where the point lies on one vessel only; more where it lies on several in 2D."""
    target = np.asarray(target_rc, dtype=np.float64).reshape(2)
    chains = []
    for v in sample.vessels:
        radius = np.broadcast_to(np.asarray(v.radius_px, np.float64), (len(v.points_rc),))
        pts, rad = _densify_with(radius, np.asarray(v.points_rc, np.float64), _CENTRELINE_STEP_PX)
        if not (np.linalg.norm(pts - target, axis=1) <= rad + COVER_MARGIN_PX + REACH_TOL_PX).any():
            continue
        ids = [v.id]
        while sample.vessels[ids[0]].parent is not None:
            ids.insert(0, sample.vessels[ids[0]].parent)
        if ids[0] == root:
            chains.append(phantom_chain(sample, ids))
    return chains


def vessel_walk(route_rc: np.ndarray | None, chains: Sequence[list[ChainVessel]], target_rc) -> bool:
    """Vessel walk: the route is a topological success (:func:`topological_success`, the same rules) along *some*
    chain of ``chains`` (:func:`point_chains`): it follows real vessels, switching only at real branch points, to
    the target pixel, along the vessel meant or along another one that passes the same pixel in 2D. A jump from
    one vessel to another where they only overlap fails it, as topological success does."""
    target = np.asarray(target_rc, dtype=np.float64).reshape(2)
    return any(
        topological_success(route_rc, RouteTruth(chain, target, target[None], np.ones(1))).success for chain in chains
    )


def truth_from_polyline(path_rc: np.ndarray, labels: np.ndarray, radius_px: np.ndarray, target_rc=None) -> RouteTruth:
    """RouteTruth from a true-route polyline alone (ARCADE, user cases): the chain is the polyline cut into runs
    of one label (``labels`` (K,) per vertex; -1 joins the run before it), each run a chain vessel that leaves
    the previous one at its end."""
    path = np.asarray(path_rc, dtype=np.float64).reshape(-1, 2)
    labels = np.asarray(labels).reshape(-1).copy()
    radius = np.asarray(radius_px, dtype=np.float64).reshape(-1)
    for k in range(len(labels)):
        if labels[k] < 0:
            labels[k] = labels[k - 1] if k else next((x for x in labels if x >= 0), 0)
    runs, start = [], 0
    for k in range(1, len(labels) + 1):
        if k == len(labels) or labels[k] != labels[start]:
            runs.append((start, k))
            start = k
    chain = []
    for n, (a, b) in enumerate(runs):
        lo = max(a - 1, 0)  # a child starts at its parent's last vertex
        pts, rad = path[lo:b], radius[lo:b]
        v = ChainVessel.from_polyline(
            int(labels[a]), pts if len(pts) > 1 else path[lo : b + 1], rad if len(pts) > 1 else radius[lo : b + 1]
        )
        if n + 1 < len(runs):
            v.branch_arc = float(v.arc[-1])
        chain.append(v)
    dense, dense_r = _densify_with(radius, path, _CENTRELINE_STEP_PX)
    target = path[-1] if target_rc is None else np.asarray(target_rc, dtype=np.float64)
    return RouteTruth(chain, target, dense, dense_r)


def radius_along(path_rc: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(K,) lumen radius (px) at each polyline point: the mask's distance transform at the nearest pixel."""
    dist = distance_transform_edt(np.asarray(mask, dtype=bool))
    idx = np.clip(np.rint(path_rc).astype(np.int64), 0, np.array(dist.shape) - 1)
    return np.maximum(dist[idx[:, 0], idx[:, 1]], 1.0)


# ----------------------------------------------------------------------------------------------------------
# Topological path success


@dataclass
class TopologyResult:
    """Outcome of :func:`topological_success`.

    Attributes:
        success: the route is a walk along the chain that ends at the target.
        explained: (K,) bool per resampled route point: the route up to there can be explained.
        furthest_vessel: highest chain index the walk reached (-1 when not even the start is explained).
        reached_target: the last point is within REACH_TOL_PX of the target.
        fail_index: first resampled route point that cannot be explained (-1 when all can).
    """

    success: bool
    explained: np.ndarray
    furthest_vessel: int
    reached_target: bool
    fail_index: int


def _step_bounds(arc: np.ndarray, back: float, forward: float) -> tuple[np.ndarray, np.ndarray]:
    """Index bounds of the arc window [arc[j] - forward, arc[j] + back] of every centreline point j."""
    lo = np.searchsorted(arc, arc - forward - 1e-9, side="left")
    hi = np.searchsorted(arc, arc + back + 1e-9, side="right")
    return lo, hi


def _advance(
    part: tuple[int, np.ndarray], lo: np.ndarray, hi: np.ndarray, allowed: np.ndarray
) -> tuple[int, np.ndarray] | None:
    """One walk step on one vessel. ``part`` = (offset, bool run): the reachable centreline points
    offset..offset + len - 1; point j is reachable next when some reachable point lies in lo[j]:hi[j] and
    ``allowed[j]``. Returns the new (offset, run), trimmed, or None when nothing is reachable."""
    a, run = part
    b = a + len(run)
    ja = int(np.searchsorted(hi, a, side="right"))
    jb = int(np.searchsorted(lo, b - 1, side="right"))
    if jb <= ja:
        return None
    c = np.concatenate([[0], np.cumsum(run)])
    top = np.minimum(hi[ja:jb], b) - a
    bot = np.maximum(lo[ja:jb], a) - a
    new = (c[np.maximum(top, 0)] - c[np.clip(bot, 0, len(run))] > 0) & allowed[ja:jb]
    nz = np.flatnonzero(new)
    if len(nz) == 0:
        return None
    return ja + int(nz[0]), new[nz[0] : nz[-1] + 1]


def _trim(full: np.ndarray) -> tuple[int, np.ndarray] | None:
    nz = np.flatnonzero(full)
    return None if len(nz) == 0 else (int(nz[0]), full[nz[0] : nz[-1] + 1])


def _merge(part: tuple[int, np.ndarray] | None, size: int, extra: np.ndarray) -> tuple[int, np.ndarray] | None:
    full = np.zeros(size, dtype=bool)
    if part is not None:
        full[part[0] : part[0] + len(part[1])] = part[1]
    return _trim(full | extra)


def _touches(part: tuple[int, np.ndarray] | None, zone: np.ndarray) -> bool:
    return part is not None and bool((part[1] & zone[part[0] : part[0] + len(part[1])]).any())


def topological_success(route_rc: np.ndarray | None, truth: RouteTruth) -> TopologyResult:
    """Topological path success of a (K, 2) (row, col) route (see the module docstring)."""
    empty = TopologyResult(False, np.zeros(0, bool), -1, False, 0)
    if route_rc is None or len(route_rc) == 0 or not truth.chain:
        return empty
    pts = resample(np.asarray(route_rc, dtype=np.float64), _WALK_STEP_PX)
    chain = truth.chain
    m = len(chain)
    # cand[i]: (K, M_i) bool, route point k within r + margin of centreline point j of vessel i; bounds[i]: the
    # centreline window one route step (<= 1 px) can move (forward FORWARD_PER_STEP px, back BACKWARD_PER_STEP).
    cand, bounds = [], []
    for v in chain:
        near = np.zeros((len(pts), len(v.arc)), dtype=bool)
        lists = cKDTree(v.points_rc).query_ball_point(pts, float(v.radius_px.max()) + COVER_MARGIN_PX)
        kk = np.repeat(np.arange(len(pts)), [len(x) for x in lists])
        jj = np.fromiter((j for x in lists for j in x), dtype=np.int64, count=len(kk))
        if len(kk):
            d = np.linalg.norm(pts[kk] - v.points_rc[jj], axis=1)
            keep = d <= v.radius_px[jj] + COVER_MARGIN_PX
            near[kk[keep], jj[keep]] = True
        cand.append(near)
        bounds.append(_step_bounds(v.arc, BACKWARD_PER_STEP * _WALK_STEP_PX, FORWARD_PER_STEP * _WALK_STEP_PX))
    windows = [v.switch_window() for v in chain]
    parent_zone = [
        None if v.branch_arc is None else np.abs(v.arc - v.branch_arc) <= windows[i] for i, v in enumerate(chain)
    ]
    child_zone = [None] + [chain[i].arc <= windows[i - 1] for i in range(1, m)]
    reach: list[tuple[int, np.ndarray] | None] = [None] * m
    reach[0] = _trim(cand[0][0] & (chain[0].arc <= 2.0 * chain[0].radius_at(0.0) + SWITCH_MARGIN_PX))
    explained = np.zeros(len(pts), bool)
    furthest, fail = -1, -1
    for k in range(len(pts)):
        if k > 0:
            reach = [None if r is None else _advance(r, *bounds[i], cand[i][k]) for i, r in enumerate(reach)]
        for i in range(m - 1):  # switches into the next chain vessel, possibly several at one point
            if _touches(reach[i], parent_zone[i]):
                reach[i + 1] = _merge(reach[i + 1], len(chain[i + 1].arc), child_zone[i + 1] & cand[i + 1][k])
        alive = [i for i in range(m) if reach[i] is not None]
        if not alive:
            fail = k
            break
        explained[k] = True
        furthest = max(furthest, alive[-1])
    reached = bool(np.linalg.norm(pts[-1] - truth.target_rc) <= REACH_TOL_PX)
    success = fail < 0 and reach[m - 1] is not None and reached
    return TopologyResult(success, explained, furthest, reached, fail)


# ----------------------------------------------------------------------------------------------------------
# Two-sided arrival


def coverage_both_ways(route_rc: np.ndarray, truth: RouteTruth) -> tuple[float, float]:
    """(precision, recall): the fraction of the route's arc length within max(2 px, r) of the true route, and of
    the true route's arc length within max(2 px, r) of the route (r: the true route's local radius)."""
    route = densify(np.asarray(route_rc, dtype=np.float64), 0.5)
    tol_true = np.maximum(truth.radius_px, ARRIVAL_MIN_TOL_PX)
    d, j = truth.tree.query(route)
    ok = d <= tol_true[j]
    w = length_weights(route)
    precision = float(w[ok].sum() / w.sum()) if w.sum() > 0 else float(ok.all())
    d2, _ = cKDTree(route).query(truth.path_rc)
    ok2 = d2 <= tol_true
    w2 = length_weights(truth.path_rc)
    recall = float(w2[ok2].sum() / w2.sum()) if w2.sum() > 0 else float(ok2.all())
    return precision, recall


def two_sided_arrival(
    route_rc: np.ndarray | None, truth: RouteTruth, min_fraction: float = ARRIVAL_MIN_FRACTION
) -> dict:
    """Two-sided arrival (module docstring): dict(arrival, reached, precision, recall)."""
    if route_rc is None or len(route_rc) == 0:
        return dict(arrival=False, reached=False, precision=0.0, recall=0.0)
    route = np.asarray(route_rc, dtype=np.float64)
    reached = bool(np.linalg.norm(route[-1] - truth.target_rc) <= REACH_TOL_PX)
    precision, recall = coverage_both_ways(route, truth)
    return dict(
        arrival=bool(reached and precision >= min_fraction and recall >= min_fraction),
        reached=reached,
        precision=precision,
        recall=recall,
    )


# ----------------------------------------------------------------------------------------------------------
# Per-junction measures


@dataclass(frozen=True)
class Cluster:
    """A junction cluster as a disk: centre (row, col), radius (px), and a kind for per-type rates
    (e.g. "bifurcation", "crossing-x", "crossing-side", "other")."""

    rc: tuple[float, float]
    radius_px: float
    kind: str = "other"
    group: int = -1


def graph_clusters(
    graph, truth: RouteTruth, kinds: dict[int, str] | None = None, margin_px: float = 2.0
) -> list[Cluster]:
    """The junction groups of ``graph`` that the true route passes, as disks: centre = mean of the group's node
    and bridge pixels, radius = their largest distance from it + the true route's local radius + ``margin_px``.
    ``kinds``: group index -> kind (default "other")."""
    out = []
    for g, grp in enumerate(graph.groups):
        parts = [graph.node_rc[grp.nodes]] + [graph.edge_paths[e] for e in grp.internal_edges]
        pix = np.concatenate(parts).astype(np.float64)
        centre = pix.mean(0)
        d, j = truth.tree.query(pix)
        r_local = float(truth.radius_px[j[np.argmin(d)]])
        radius = float(np.linalg.norm(pix - centre, axis=1).max()) + r_local + margin_px
        if d.min() <= r_local + margin_px:
            out.append(Cluster((float(centre[0]), float(centre[1])), radius, (kinds or {}).get(g, "other"), g))
    return out


def junction_transitions(route_rc: np.ndarray | None, truth: RouteTruth, clusters: list[Cluster]) -> list[dict]:
    """Per cluster the true route passes: dict(kind, group, passed, correct) (module docstring)."""
    true_arc = truth.path_arc
    tol_true = truth.radius_px + COVER_MARGIN_PX
    route = None if route_rc is None or len(route_rc) == 0 else densify(np.asarray(route_rc, np.float64), 1.0)
    route_arc = None if route is None else arc_length(route)
    out = []
    for c in clusters:
        centre = np.asarray(c.rc)
        inside_true = np.flatnonzero(np.linalg.norm(truth.path_rc - centre, axis=1) <= c.radius_px)
        if len(inside_true) == 0:
            continue
        t_in, t_out = true_arc[inside_true[0]], true_arc[inside_true[-1]]
        rec = dict(kind=c.kind, group=c.group, passed=False, correct=False)
        if route is not None:
            inside = np.flatnonzero(np.linalg.norm(route - centre, axis=1) <= c.radius_px)
            if len(inside):
                rec["passed"] = True
                k0, k1 = inside[0], inside[-1]
                before = np.flatnonzero((route_arc < route_arc[k0]) & (route_arc >= route_arc[k0] - ARM_PX))
                after = np.flatnonzero((route_arc > route_arc[k1]) & (route_arc <= route_arc[k1] + ARM_PX))
                ok = True
                for arm, allowed in ((before, true_arc <= t_in + 1.0), (after, true_arc >= t_out - 1.0)):
                    if len(arm) == 0:
                        continue
                    sub = np.flatnonzero(allowed)
                    if len(sub) == 0:
                        ok = False
                        continue
                    d, j = cKDTree(truth.path_rc[sub]).query(route[arm])
                    ok &= bool(np.all(d <= tol_true[sub][j]))
                rec["correct"] = bool(ok)
        out.append(rec)
    return out


def configuration_accuracy(
    transitions: np.ndarray,
    predicted_prob: np.ndarray,
    truth_label: np.ndarray,
    kinds: dict[int, str] | None = None,
    threshold: float = 0.5,
) -> dict[str, tuple[int, int]]:
    """Whole-cluster configuration accuracy of a transition scorer: kind -> (correct clusters, clusters), plus
    "all". ``transitions`` (T, 3) rows (group, edge_a, edge_b); ``predicted_prob`` (T,); ``truth_label`` (T,) {0, 1}.
    A cluster is correct when every one of its pairs is predicted (p >= threshold) as its label."""
    trans = np.asarray(transitions).reshape(-1, 3)
    hit = (np.asarray(predicted_prob) >= threshold) == (np.asarray(truth_label) > 0)
    per_group: dict[int, bool] = {}
    for (g, _, _), h in zip(trans.tolist(), hit.tolist()):
        per_group[g] = per_group.get(g, True) and bool(h)
    out: dict[str, list[int]] = {"all": [0, 0]}
    for g, ok in per_group.items():
        for key in {"all", (kinds or {}).get(g, "other")}:
            cell = out.setdefault(key, [0, 0])
            cell[0] += int(ok)
            cell[1] += 1
    return {k: (v[0], v[1]) for k, v in out.items()}


# ----------------------------------------------------------------------------------------------------------
# Sanity routes


def join_ends(route_rc: np.ndarray | None, source_rc, target_rc, mask: np.ndarray) -> np.ndarray | None:
    """The route with straight joins from ``source_rc`` to its first point and from its last point to
    ``target_rc``, each added only when it runs inside ``mask`` (the lumen): a skeleton stops about a radius short
    of a vessel's end, and the route a user asked for starts and ends at the given points."""
    if route_rc is None or len(route_rc) == 0:
        return route_rc
    route = np.asarray(route_rc, dtype=np.float64)
    parts = [route]

    def inside(a, b) -> bool:
        seg = densify(np.stack([a, b]), 0.5)
        idx = np.clip(np.rint(seg).astype(np.int64), 0, np.array(mask.shape) - 1)
        return bool(mask[idx[:, 0], idx[:, 1]].all())

    src, tgt = np.asarray(source_rc, dtype=np.float64), np.asarray(target_rc, dtype=np.float64)
    if np.linalg.norm(route[0] - src) > 0.5 and inside(src, route[0]):
        parts.insert(0, src[None])
    if np.linalg.norm(route[-1] - tgt) > 0.5 and inside(route[-1], tgt):
        parts.append(tgt[None])
    return np.concatenate(parts)


def straight_line(source_rc, target_rc) -> np.ndarray:
    """(K, 2) points 1 px apart on the segment from source to target (the trivial baseline)."""
    return densify(np.stack([np.asarray(source_rc, float), np.asarray(target_rc, float)]), 1.0)


def score_route(route_rc: np.ndarray | None, truth: RouteTruth, clusters: list[Cluster] | None = None) -> dict:
    """Every route measure of one route: topological (bool), arrival (two-sided), reached, precision, recall,
    and the per-junction records (``junctions``: list of dicts) when ``clusters`` are given."""
    topo = topological_success(route_rc, truth)
    arr = two_sided_arrival(route_rc, truth)
    out = dict(topological=topo.success, furthest_vessel=topo.furthest_vessel, **arr)
    if clusters is not None:
        out["junctions"] = junction_transitions(route_rc, truth, clusters)
    return out


__all__ = [
    "ChainVessel",
    "RouteTruth",
    "TopologyResult",
    "Cluster",
    "truth_from_phantom",
    "phantom_truth",
    "phantom_chain",
    "point_chains",
    "vessel_walk",
    "truth_from_polyline",
    "radius_along",
    "topological_success",
    "two_sided_arrival",
    "coverage_both_ways",
    "graph_clusters",
    "junction_transitions",
    "configuration_accuracy",
    "straight_line",
    "score_route",
    "densify",
    "arc_length",
    "resample",
    "off_route_pixel_costs",
    "random_pixel_costs",
    "join_ends",
]


# ----------------------------------------------------------------------------------------------------------
# Pixel costs for the ceilings and the random walk


def off_route_pixel_costs(
    edge_paths: list[np.ndarray], truth: RouteTruth, on_route_cost: float = 1e-3
) -> list[np.ndarray]:
    """Per edge, (K,) cost of each skeleton pixel: 1 when it lies farther than r + COVER_MARGIN_PX from the true
    route (r: the true route's local radius), else ``on_route_cost``. Summed without a cap, the cheapest route
    is the one of least off-route length the graph allows (ties: the shortest): the ceiling of a graph
    representation. (Capping each edge's cost, as p = exp(-off) clipped at 1e-6 did, made a long, wholly wrong
    edge cost the same as one with 14 bad pixels.)"""
    out = []
    tol = truth.radius_px + COVER_MARGIN_PX
    for path in edge_paths:
        d, j = truth.tree.query(np.asarray(path, dtype=np.float64))
        out.append(np.where(d > tol[j], 1.0, on_route_cost))
    return out


def random_pixel_costs(edge_paths: list[np.ndarray], seed: int) -> list[np.ndarray]:
    """Per edge, (K,) pixel costs that sum to a random weight in [0, 1) per edge (Dijkstra on random edge
    weights: the random skeleton walk of the sanity rows)."""
    rng = np.random.default_rng(seed)
    return [np.full(len(p), w / max(len(p), 1)) for p, w in zip(edge_paths, rng.random(len(edge_paths)))]
