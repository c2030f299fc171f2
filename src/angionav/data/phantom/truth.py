"""Ground truth from the 3D tree and its projection: bifurcations, apparent crossings, true routes."""

from __future__ import annotations

import cv2
import networkx as nx
import numpy as np

from angionav.data.phantom.render import Footprint
from angionav.data.phantom.types import Bifurcation, Crossing, TrueRoute, Vessel

CONTACT_MARGIN_MM = 1.0  # tubes closer than r_a + r_b + this in 3D touch: a junction, not a crossing
MIN_CROSSING_AREA_PX = 3


def bifurcations(vessels: list[Vessel]) -> list[Bifurcation]:
    """One :class:`Bifurcation` per non-root vessel, at its parent's branch point (pixels)."""
    out = []
    for v in vessels:
        if v.parent is not None:
            parent = vessels[v.parent]
            out.append(Bifurcation(rc=parent.points_rc[v.branch_index].copy(), parent=parent.id, child=v.id))
    return out


def centreline_graph(vessels: list[Vessel]) -> nx.Graph:
    """The projected centreline tree: one node per centreline point, edges along vessels and at branches.

    Nodes are ``(vessel_id, index)`` with attributes ``rc`` (2,) px, ``depth_mm``, ``radius_px`` and
    ``vessel``; a child's first point is its parent's branch point, so the child starts at index 1 and is
    joined to ``(parent, branch_index)``. Edges carry ``vessel`` (the child's id on a branch edge),
    ``depth_mm`` (mean of the two ends) and ``length_px``. Bifurcations are the degree-3 nodes.
    """
    graph = nx.Graph()
    for v in vessels:
        start = 0 if v.parent is None else 1
        for k in range(start, len(v.points_rc)):
            graph.add_node(
                (v.id, k),
                rc=v.points_rc[k],
                depth_mm=float(v.depth_mm[k]),
                radius_px=float(v.radius_px[k]),
                vessel=v.id,
            )
        previous = [(v.id, k) for k in range(start, len(v.points_rc) - 1)]
        if v.parent is not None and len(v.points_rc) > 1:
            previous.insert(0, (v.parent, v.branch_index))
        for k, node in enumerate(previous):
            nxt = (v.id, start + k + (0 if v.parent is not None else 1))
            a, b = graph.nodes[node], graph.nodes[nxt]
            graph.add_edge(
                node,
                nxt,
                vessel=v.id,
                depth_mm=(a["depth_mm"] + b["depth_mm"]) / 2,
                length_px=float(np.linalg.norm(a["rc"] - b["rc"])),
            )
    return graph


def _direction_2d(v: Vessel, index: int) -> np.ndarray:
    lo, hi = max(index - 3, 0), min(index + 3, len(v.points_rc) - 1)
    d = v.points_rc[hi] - v.points_rc[lo]
    return d / (np.linalg.norm(d) + 1e-12)


def find_crossings(vessels: list[Vessel], footprints: list[Footprint | None]) -> list[Crossing]:
    """Every 2D overlap of two projected tubes whose 3D centrelines do not touch there.

    Each connected overlap region (8-connected) of a vessel pair is one crossing, unless some pixel of it
    maps to centreline points closer in 3D than r_a + r_b + CONTACT_MARGIN_MM (then the two tubes really
    meet: a bifurcation or siblings leaving one point), or it has fewer than MIN_CROSSING_AREA_PX pixels.
    ``rc`` is the overlap pixel nearest the region's centroid; depth separation is measured there.
    """
    out: list[Crossing] = []
    for i, fa in enumerate(footprints):
        if fa is None:
            continue
        for j in range(i + 1, len(footprints)):
            fb = footprints[j]
            if fb is None:
                continue
            r0, c0 = max(fa.r0, fb.r0), max(fa.c0, fb.c0)
            r1 = min(fa.r0 + fa.covered.shape[0], fb.r0 + fb.covered.shape[0])
            c1 = min(fa.c0 + fa.covered.shape[1], fb.c0 + fb.covered.shape[1])
            if r1 <= r0 or c1 <= c0:
                continue
            sa = (slice(r0 - fa.r0, r1 - fa.r0), slice(c0 - fa.c0, c1 - fa.c0))
            sb = (slice(r0 - fb.r0, r1 - fb.r0), slice(c0 - fb.c0, c1 - fb.c0))
            overlap = fa.covered[sa] & fb.covered[sb]
            if overlap.sum() < MIN_CROSSING_AREA_PX:
                continue
            count, labels = cv2.connectedComponents(overlap.astype(np.uint8), connectivity=8)
            va, vb = vessels[i], vessels[j]
            ia_all, ib_all = fa.index[sa], fb.index[sb]
            for label in range(1, count):
                rr, cc = np.nonzero(labels == label)
                if len(rr) < MIN_CROSSING_AREA_PX:
                    continue
                ia, ib = ia_all[rr, cc], ib_all[rr, cc]
                gap = np.linalg.norm(va.points_3d[ia] - vb.points_3d[ib], axis=1)
                if np.any(gap <= va.radius_mm[ia] + vb.radius_mm[ib] + CONTACT_MARGIN_MM):
                    continue
                k = int(np.argmin((rr - rr.mean()) ** 2 + (cc - cc.mean()) ** 2))
                cos = abs(float(_direction_2d(va, int(ia[k])) @ _direction_2d(vb, int(ib[k]))))
                out.append(
                    Crossing(
                        rc=np.array([rr[k] + r0, cc[k] + c0], dtype=np.float64),
                        a=va.id,
                        b=vb.id,
                        depth_separation_mm=float(abs(va.depth_mm[ia[k]] - vb.depth_mm[ib[k]])),
                        index_a=int(ia[k]),
                        index_b=int(ib[k]),
                        angle_deg=float(np.degrees(np.arccos(min(cos, 1.0)))),
                        area_px=int(len(rr)),
                    )
                )
    return out


def route_extent(vessels: list[Vessel], chain: list[int]) -> list[int]:
    """Last point index of each vessel of ``chain`` (root first) that the route uses."""
    ends = [vessels[nxt].branch_index for nxt in chain[1:]]
    return ends + [len(vessels[chain[-1]].points_rc) - 1]


def distal_ends(vessels: list[Vessel]) -> list[int]:
    """Ids of the vessels whose last point is a distal end (no child leaves there): every vessel except
    those that end in a split (left main, the RCA at the crux)."""
    split_at_end = {
        v.parent for v in vessels if v.parent is not None and v.branch_index == len(vessels[v.parent].points_rc) - 1
    }
    return [v.id for v in vessels if v.id not in split_at_end]


def true_routes(vessels: list[Vessel], crossings: list[Crossing]) -> list[TrueRoute]:
    """The route from the ostium to every distal end (:func:`distal_ends`), with the crossings it passes.

    A route passes a crossing when the crossing involves a vessel of the route at a centreline index
    the route uses (for LAD's route: all of LM and LAD, but none of the circumflex).
    """
    routes = []
    for leaf in distal_ends(vessels):
        chain = [leaf]
        while vessels[chain[0]].parent is not None:
            chain.insert(0, vessels[chain[0]].parent)
        ends = route_extent(vessels, chain)
        parts = [vessels[chain[0]].points_rc[: ends[0] + 1]]
        parts += [vessels[vid].points_rc[1 : end + 1] for vid, end in zip(chain[1:], ends[1:])]
        used = dict(zip(chain, ends))
        passed = [
            n
            for n, c in enumerate(crossings)
            if (c.a in used and c.index_a <= used[c.a]) or (c.b in used and c.index_b <= used[c.b])
        ]
        routes.append(TrueRoute(target=leaf, vessels=chain, path_rc=np.concatenate(parts), crossings=passed))
    return routes
