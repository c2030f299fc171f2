"""Local geometry of every transition (group, edge_a, edge_b): the cues that tell a crossing from a bifurcation.

The GAT's default pair features (``reasoning.gat.PAIR_FEATURES``) measure the turn on chords from a group's
centre to the far ends of its two edges, which on a long, curved edge says little about the junction itself.
These columns measure at the junction (``TRANSITION_FEATURES``, one row per ``build.transition_pairs`` row):

* ``cos_turn_near`` / ``cos_turn_far``: cosine of the turn (1 = straight on) from edge_a into edge_b, on the
  branch directions at 5-15 px and 10-30 px from each edge's own junction node (``features.branch_direction``);
* ``abs_log_width_ratio``: |log(w_a / w_b)| of the local mask radius (median over each edge's 3rd-15th pixel);
* ``width_a_rel`` + ``width_b_rel``: the two local widths over the group's widest arm (summed, symmetric);
* ``turn_excess``: turn(a, b) minus the smallest turn from a into any other arm, plus the same for b (0 when each
  is the other's straightest continuation, as the two arms of one vessel passing a crossing);
* ``partner``: 1 when a four-arm group's best pairing into two through-paths (smallest worst turn) pairs a with b;
* ``pairing_turn``: that pairing's worst turn (rad; pi when the group has not four arms);
* ``arms``: the group's number of arms; ``span``: the largest distance (px) between the group's nodes.

All are symmetric in (a, b), as transitions are unordered pairs.
"""

from __future__ import annotations

import itertools

import numpy as np

from angionav.graph.build import transition_pairs
from angionav.graph.crossings import travel_turn
from angionav.graph.features import branch_direction, radius_at
from angionav.graph.types import VesselGraph

TRANSITION_FEATURES = (
    "cos_turn_near",
    "cos_turn_far",
    "abs_log_width_ratio",
    "width_rel_sum",
    "turn_excess",
    "partner",
    "pairing_turn",
    "arms",
    "span",
)


def _turn(d_in: np.ndarray, d_out: np.ndarray) -> float:
    """``crossings.travel_turn``, with a right angle where an arm is too short to have a direction."""
    return travel_turn(d_in, d_out) if d_in.any() and d_out.any() else np.pi / 2


def _best_pairing(arms: list[int], turn: dict[tuple[int, int], float]) -> tuple[dict[int, int], float]:
    """The pairing of four arms into two through-paths with the smallest worst turn, and that turn."""
    a, b, c, d = arms
    options = [((a, b), (c, d)), ((a, c), (b, d)), ((a, d), (b, c))]
    best = min(options, key=lambda pr: max(turn[pr[0]], turn[pr[1]]))
    partner = {x: y for p, q in best for x, y in ((p, q), (q, p))}
    return partner, max(turn[best[0]], turn[best[1]])


def transition_geometry(graph: VesselGraph, transitions: np.ndarray | None = None) -> np.ndarray:
    """(T, len(TRANSITION_FEATURES)) float32 local geometry of each transition (module docstring)."""
    trans = transition_pairs(graph) if transitions is None else np.asarray(transitions)
    out = np.zeros((len(trans), len(TRANSITION_FEATURES)), dtype=np.float32)
    if len(trans) == 0:
        return out
    parts = {}  # (group, arm): the arm's 3rd-15th pixels from its junction node, where its local width is read
    for g in sorted({int(x) for x in trans[:, 0]}):
        grp = graph.groups[g]
        nodes = set(grp.nodes)
        for e in set(grp.external_edges):
            u, v = (int(x) for x in graph.edges[e])
            path = graph.edge_paths[e] if u in nodes else graph.edge_paths[e][::-1]
            parts[(g, e)] = path[3:16] if len(path) > 6 else path
    # the mask's distance transform at those pixels only (``features.radius_at``: the same values as a whole
    # ``distance_transform_edt``, at a fraction of its time on a 512 px mask)
    sizes = [len(part) for part in parts.values()]
    pixels = np.concatenate([np.asarray(part).reshape(-1, 2) for part in parts.values()]) if parts else np.zeros((0, 2))
    radius = np.split(radius_at(graph.mask, pixels.astype(np.int64)), np.cumsum(sizes)[:-1]) if parts else []
    part_radius = dict(zip(parts, radius))
    per_group: dict[int, tuple] = {}

    def group_geometry(g: int):
        if g in per_group:
            return per_group[g]
        grp = graph.groups[g]
        nodes = set(grp.nodes)
        arms = sorted(set(grp.external_edges))
        near, far, width = {}, {}, {}
        for e in arms:
            u, v = (int(x) for x in graph.edges[e])
            node = u if u in nodes else v
            near[e] = branch_direction(graph, e, node)
            far[e] = branch_direction(graph, e, node, pixels=20, skip=10)
            r = part_radius[(g, e)]
            width[e] = float(np.median(r)) if len(r) else 1.0
        turn = {(a, b): _turn(near[a], near[b]) for a in arms for b in arms if a != b}
        partner, pairing_turn = _best_pairing(arms, turn) if len(arms) == 4 else ({}, np.pi)
        rc = graph.node_rc[grp.nodes].astype(float)
        span = max((float(np.hypot(*(p - q))) for p, q in itertools.combinations(rc, 2)), default=0.0)
        per_group[g] = (arms, near, far, width, turn, partner, pairing_turn, span)
        return per_group[g]

    for t, (g, a, b) in enumerate(trans.tolist()):
        arms, near, far, width, turn, partner, pairing_turn, span = group_geometry(g)
        widest = max(max(width.values()), 1e-6)
        wa, wb = max(width[a], 1e-6), max(width[b], 1e-6)
        best_a = min(turn[(a, c)] for c in arms if c != a)
        best_b = min(turn[(b, c)] for c in arms if c != b)
        out[t] = (
            np.cos(turn[(a, b)]),
            np.cos(_turn(far[a], far[b])),
            abs(np.log(wa / wb)),
            (wa + wb) / widest,
            (turn[(a, b)] - best_a) + (turn[(a, b)] - best_b),
            float(partner.get(a) == b),
            pairing_turn,
            len(arms),
            span,
        )
    return out


__all__ = ["TRANSITION_FEATURES", "transition_geometry"]
