"""Route planning on the vessel graph: the planners over one search, smoothing, cases, metrics.

``plan_route(graph, source_rc, target_rc, planner=...)`` is the entry point (``plan_routes(..., k=...)`` gives the
k cheapest routes); ``planner`` is one of ``dijkstra`` (arc length), ``heuristic`` (explicit geometric rules),
``gat`` (paper: -log p_ij), ``gat_transitions`` (-log continuation probabilities over (junction, incoming edge)
states), ``gat_ranked`` (the best of the k cheapest ``gat_transitions`` routes by a route ranker,
``planning.ranking``), ``gat_verified`` (the best of them by a route verifier over the image evidence along each,
``planning.verifier``), ``crossing_aware`` (geometric arm pairing at crossing clusters) and ``route_map`` (least
expected off-route length under a route map of the whole image, ``reasoning.route_map``).
"""

from __future__ import annotations

from angionav.planning.errors import PlanningError
from angionav.planning.planners import PLANNERS, PlannedRoute, concat_routes, plan_route, plan_routes
from angionav.planning.scores import GraphScores, score_graph

__all__ = [
    "PLANNERS",
    "GraphScores",
    "PlannedRoute",
    "PlanningError",
    "concat_routes",
    "plan_route",
    "plan_routes",
    "score_graph",
]
