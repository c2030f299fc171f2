"""The planners' one error class (re-exported by ``angionav.planning``)."""

from __future__ import annotations

from angionav.errors import AngionavError


class PlanningError(AngionavError, ValueError):
    """A route cannot be planned: a point is too far from any centreline, or source and target lie on
    different connected components, or no route satisfies the planner's rules. One-line message."""
