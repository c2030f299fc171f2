"""Mask -> skeleton -> vessel graph -> features; labels and cached graph datasets.

The light, always-needed entry points are re-exported here; ``patches`` and ``dataset`` (torch, PyG)
are imported from their modules.
"""

from angionav.graph.build import (
    EDGE_FEATURE_NAMES,
    NODE_FEATURE_NAMES,
    build_vessel_graph,
    junction_groups,
    transition_pairs,
)
from angionav.graph.features import branch_direction
from angionav.graph.types import ENDPOINT, JUNCTION, LOOP_ANCHOR, JunctionGroup, VesselGraph

__all__ = [
    "EDGE_FEATURE_NAMES",
    "NODE_FEATURE_NAMES",
    "ENDPOINT",
    "JUNCTION",
    "LOOP_ANCHOR",
    "JunctionGroup",
    "VesselGraph",
    "branch_direction",
    "build_vessel_graph",
    "junction_groups",
    "transition_pairs",
]
