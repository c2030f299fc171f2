"""Explicit geometric rules at junction groups: direction continuity, diameter consistency, crossing tests.

The rules, applied at every junction group (a junction or a short-bridge junction cluster):

1. Direction continuity: continuing from edge a into edge b costs ``angle_weight * turn(a, b)`` where
   ``turn`` (rad, in [0, pi]) is the angle between the direction of travel arriving along a and the direction
   leaving along b (0 = straight on).
2. Diameter consistency: it also costs ``diameter_weight * |log(d_a / d_b)|``.
3. Crossing test: a group with exactly four external edges is a crossing when it is a single degree-4 node,
   or when it is a cluster whose best pairing of the four edges into two continuations has both turns below
   ``straight_deg``. At a crossing the route may only continue straight (into the partner of its incoming edge
   under that pairing); every turn there is forbidden.
"""

from __future__ import annotations

import numpy as np

from angionav.graph.features import branch_direction
from angionav.graph.types import VesselGraph


def turn_angle(dir_in_at_node: np.ndarray, dir_out_at_node: np.ndarray) -> float:
    """Turn (rad) when arriving along an edge whose direction away from its node is ``dir_in_at_node`` and
    leaving along ``dir_out_at_node``: 0 straight on, pi a full reversal."""
    travel = -dir_in_at_node
    return float(np.arccos(np.clip(np.dot(travel, dir_out_at_node), -1.0, 1.0)))


class JunctionRules:
    """The rule set above, evaluated lazily per group and cached.

    Args:
        graph: the vessel graph; groups: its effective junction groups (see ``routing_graph``).
        angle_weight: cost per radian of turn; diameter_weight: cost per unit |log diameter ratio|.
        straight_deg: largest turn (degrees) that still counts as "straight on" in the crossing test.
    """

    def __init__(
        self,
        graph: VesselGraph,
        groups,
        angle_weight: float = 0.25,
        diameter_weight: float = 2.0,
        straight_deg: float = 40.0,
    ) -> None:
        self.graph, self.groups = graph, groups
        self.angle_weight, self.diameter_weight = angle_weight, diameter_weight
        self.straight = np.deg2rad(straight_deg)
        self.diameter = graph.edge_features.get("diameter")
        self._turns: dict[int, dict[tuple[int, int], float]] = {}
        self._partner: dict[int, dict[int, int] | None] = {}

    def _attach(self, group: int, edge: int) -> int:
        u, v = (int(x) for x in self.graph.edges[edge])
        return u if u in self.groups[group].nodes else v

    def turns(self, group: int) -> dict[tuple[int, int], float]:
        """(edge_a, edge_b) -> turn (rad) for every ordered pair of external edges of ``group``."""
        if group not in self._turns:
            ext = self.groups[group].external_edges
            dirs = {e: branch_direction(self.graph, e, self._attach(group, e)) for e in ext}
            self._turns[group] = {(a, b): turn_angle(dirs[a], dirs[b]) for a in ext for b in ext if a != b}
        return self._turns[group]

    def crossing_partner(self, group: int) -> dict[int, int] | None:
        """edge -> its straight-on partner when ``group`` is a crossing by rule 3, else None."""
        if group in self._partner:
            return self._partner[group]
        grp, partner = self.groups[group], None
        ext = grp.external_edges
        if len(ext) == 4:
            turns = self.turns(group)
            a = ext[0]
            pairings = [((a, b), tuple(e for e in ext if e not in (a, b))) for b in ext[1:]]
            best = min(pairings, key=lambda pr: max(turns[pr[0]], turns[pr[1]]))
            worst_turn = max(turns[best[0]], turns[best[1]])
            if len(grp.nodes) == 1 or worst_turn <= self.straight:
                partner = {}
                for x, y in best:
                    partner[x], partner[y] = y, x
        self._partner[group] = partner
        return partner

    def is_crossing(self, group: int) -> bool:
        """Rule 3 verdict for ``group``."""
        return self.crossing_partner(group) is not None

    def cost(self, group: int, edge_a: int, edge_b: int) -> float:
        """Rule cost of continuing from ``edge_a`` into ``edge_b`` at ``group``; ``inf`` = forbidden turn."""
        partner = self.crossing_partner(group)
        if partner is not None:
            return 0.0 if partner.get(edge_a) == edge_b else np.inf
        cost = self.angle_weight * self.turns(group)[(edge_a, edge_b)]
        if self.diameter is not None:
            da, db = float(self.diameter[edge_a]), float(self.diameter[edge_b])
            if da > 0 and db > 0:
                cost += self.diameter_weight * abs(np.log(da / db))
        return cost
