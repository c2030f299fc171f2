"""The vessel graph: the one data structure shared by graph construction, reasoning and planning.

Coordinates are pixel (row, col) everywhere inside the package (named ``*_rc``); the user-facing
``[x, y]`` of ``plan.py`` is converted at the pipeline boundary (x = col, y = row).
Lengths and diameters are millimetres when ``spacing`` is known, else pixels (spacing = (1, 1)).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

ENDPOINT, JUNCTION, LOOP_ANCHOR = 0, 1, 2
"""``node_kind`` values: degree-1 endpoint, degree>=3 junction, a node placed on a closed loop or
an isolated skeleton piece that has no key node of its own (so it is never dropped silently)."""


@dataclass
class JunctionGroup:
    """A junction or a junction cluster: the place where a route chooses where to go next.

    A single degree>=3 junction is a group of one node with no internal edges. Two (or more) junctions
    joined by short edges (as an oblique crossing of two tubes skeletonises) form one group whose
    ``internal_edges`` are those short bridges.

    Attributes:
        nodes: node indices in the group.
        internal_edges: edge indices whose both ends are in the group.
        external_edges: edge indices with exactly one end in the group (the branches that meet here).
    """

    nodes: list[int]
    internal_edges: list[int]
    external_edges: list[int]


@dataclass
class VesselGraph:
    """Skeleton graph of a vessel mask.

    Attributes:
        shape: (H, W) of the mask.
        spacing: (s_row, s_col) millimetres per pixel; (1.0, 1.0) means lengths are in pixels.
        node_rc: (N, 2) int pixel position of each key node.
        node_kind: (N,) int, ENDPOINT / JUNCTION / LOOP_ANCHOR.
        edges: (E, 2) int node indices (u, v); u == v for a closed loop.
        edge_paths: E arrays of shape (K, 2), the ordered skeleton pixels from node u to node v,
            both end pixels included.
        edge_features: name -> (E,) float: at least ``turning_angle`` (rad), ``length`` (mm or px),
            ``diameter`` (mm or px).
        node_features: name -> (N,) float: at least ``mean_turning_angle``, ``max_diameter``,
            ``mean_length``.
        groups: junction groups (see JunctionGroup), each junction node in exactly one group.
        skeleton: (H, W) bool pruned skeleton; mask: (H, W) bool closed mask the graph came from.
        pruned: what spur pruning removed, so nothing disappears silently: counts ``spurs`` (endpoint
            branches below L_min), ``pieces`` (isolated paths below L_min), ``pixels`` (isolated pixels).
        edge_attrs: name -> (E,) per-edge annotations that are not model features: ``gap_kind`` (0 segmented
            vessel, else ``angionav.graph.gaps`` GAP / SOURCE_EXTENSION / TARGET_EXTENSION), ``gap_length``
            (length over painted, off-mask pixels, graph units) and ``gap_prob`` (their mean vessel probability).
    """

    shape: tuple[int, int]
    spacing: tuple[float, float]
    node_rc: np.ndarray
    node_kind: np.ndarray
    edges: np.ndarray
    edge_paths: list[np.ndarray]
    edge_features: dict[str, np.ndarray] = field(default_factory=dict)
    node_features: dict[str, np.ndarray] = field(default_factory=dict)
    groups: list[JunctionGroup] = field(default_factory=list)
    skeleton: np.ndarray | None = None
    mask: np.ndarray | None = None
    pruned: dict[str, int] = field(default_factory=dict)
    edge_attrs: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def num_nodes(self) -> int:
        return int(len(self.node_rc))

    @property
    def num_edges(self) -> int:
        return int(len(self.edges))

    def degree(self) -> np.ndarray:
        """(N,) number of edge ends at each node (a loop counts twice)."""
        deg = np.zeros(self.num_nodes, dtype=np.int64)
        if self.num_edges:
            np.add.at(deg, self.edges[:, 0], 1)
            np.add.at(deg, self.edges[:, 1], 1)
        return deg

    def incident_edges(self, node: int) -> list[int]:
        """Edge indices touching ``node``."""
        hit = (self.edges[:, 0] == node) | (self.edges[:, 1] == node)
        return [int(e) for e in np.flatnonzero(hit)]

    def group_of_node(self) -> dict[int, int]:
        """node index -> index into ``groups`` (junction nodes only)."""
        return {n: g for g, grp in enumerate(self.groups) for n in grp.nodes}
