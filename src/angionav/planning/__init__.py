"""Route planning on the vessel graph: four planners over the same search, smoothing, cases, metrics.

``plan_route(graph, source_rc, target_rc, planner=...)`` is the entry point; ``planner`` is one of
``dijkstra`` (arc length), ``heuristic`` (explicit geometric rules), ``gat`` (paper: -log p_ij) and
``gat_transitions`` (-log continuation probabilities over (junction, incoming edge) states).
"""

from __future__ import annotations

from angionav.planning.errors import PlanningError
from angionav.planning.planners import PLANNERS, PlannedRoute, plan_route
from angionav.planning.scores import GraphScores, score_graph

__all__ = ["PLANNERS", "GraphScores", "PlannedRoute", "PlanningError", "plan_route", "score_graph"]
