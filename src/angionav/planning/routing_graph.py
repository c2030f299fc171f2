"""The vessel graph prepared for search: snapping points to centrelines and splitting edges virtually.

A source or target rarely sits on a key node. It snaps to the nearest skeleton pixel of an edge; when that
pixel is inside the edge, the edge is split there into *pieces* and the point becomes a virtual node. Pieces
``0..E-1`` are the graph's own edges (a split edge keeps its id but leaves the adjacency); split pieces follow.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from angionav.graph.types import JUNCTION, JunctionGroup, VesselGraph
from angionav.planning.errors import PlanningError


@dataclass(frozen=True)
class SnapPoint:
    """A point snapped to the centreline: pixel ``index`` along ``graph.edge_paths[edge]``.

    ``node`` is the key node when the snapped pixel is an end of the edge, else None (a virtual split).
    ``distance_px`` is the Euclidean pixel distance from the given point to the snapped pixel.
    """

    edge: int
    index: int
    rc: tuple[int, int]
    distance_px: float
    node: int | None


@dataclass(frozen=True)
class Piece:
    """A stretch of edge ``parent`` from pixel ``i0`` (at node ``u``) to pixel ``i1`` (at node ``v``), i0 <= i1."""

    u: int
    v: int
    parent: int
    i0: int
    i1: int


def effective_groups(graph: VesselGraph) -> list[JunctionGroup]:
    """``graph.groups`` plus a one-node group for every junction (degree >= 3) that no group covers, so
    hand-built graphs without groups still have a place to decide at."""
    groups = list(graph.groups)
    covered = {n for grp in groups for n in grp.nodes}
    deg = graph.degree()
    for n in range(graph.num_nodes):
        if n not in covered and (deg[n] >= 3 or graph.node_kind[n] == JUNCTION):
            groups.append(JunctionGroup(nodes=[n], internal_edges=[], external_edges=graph.incident_edges(n)))
    return groups


class RoutingGraph:
    """Search-ready view of one VesselGraph (built once per graph, reused by every query; see ``prepare``).

    Attributes:
        graph: the VesselGraph.
        groups: effective junction groups; ``node_group``: (N,) group index or -1.
        internal: (E,) bool, edge is a bridge inside a group.
        cum_length: per edge, (K,) cumulative arc length (graph units) along its pixel path.
        edge_length: (E,) arc length of each edge in graph units (mm or px).
        diag: image diagonal in graph units, the scale that makes lengths unitless in cost sums.
    """

    def __init__(self, graph: VesselGraph) -> None:
        self.graph = graph
        self.groups = effective_groups(graph)
        self.node_group = np.full(graph.num_nodes, -1, dtype=np.int64)
        for g, grp in enumerate(self.groups):
            self.node_group[grp.nodes] = g
        self.internal = np.zeros(graph.num_edges, dtype=bool)
        for grp in self.groups:
            self.internal[grp.internal_edges] = True
        metric = np.asarray(graph.spacing, dtype=np.float64)
        self.cum_length = []
        for path in graph.edge_paths:
            steps = np.linalg.norm(np.diff(path.astype(np.float64), axis=0) * metric, axis=1)
            self.cum_length.append(np.concatenate([[0.0], np.cumsum(steps)]))
        self.edge_length = np.array([c[-1] for c in self.cum_length], dtype=np.float64)
        h, w = graph.shape
        self.diag = float(np.hypot(h * metric[0], w * metric[1]))
        # Snapping candidates: every pixel of every edge that is not a bridge inside a junction cluster.
        snap_edges = [e for e in range(graph.num_edges) if not self.internal[e]] or list(range(graph.num_edges))
        pix, owner, index = [], [], []
        for e in snap_edges:
            path = graph.edge_paths[e]
            pix.append(path)
            owner.append(np.full(len(path), e))
            index.append(np.arange(len(path)))
        if not pix:
            raise PlanningError("the vessel graph has no edges: nothing to plan a route on")
        self._pix = np.concatenate(pix).astype(np.float64)
        self._owner = np.concatenate(owner)
        self._index = np.concatenate(index)
        self._tree = cKDTree(self._pix)
        self.component = _edge_components(graph)
        self.rules_cache: dict = {}

    def snap(self, point_rc: tuple[float, float], tolerance_px: float, name: str = "point") -> SnapPoint:
        """Snap a (row, col) pixel point to the nearest centreline pixel.

        Raises:
            PlanningError: no centreline pixel within ``tolerance_px`` (message gives the point as x,y).
        """
        dist, k = self._tree.query(np.asarray(point_rc, dtype=np.float64))
        if not np.isfinite(dist) or dist > tolerance_px:
            r, c = point_rc
            raise PlanningError(
                f"{name} (x={c:g}, y={r:g}) is {dist:.1f} px from the nearest vessel centreline "
                f"(tolerance {tolerance_px:g} px)"
            )
        e, i = int(self._owner[k]), int(self._index[k])
        last = len(self.graph.edge_paths[e]) - 1
        node = None
        if i == 0:
            node = int(self.graph.edges[e, 0])
        elif i == last:
            node = int(self.graph.edges[e, 1])
        rc = tuple(int(v) for v in self.graph.edge_paths[e][i])
        return SnapPoint(edge=e, index=i, rc=rc, distance_px=float(dist), node=node)

    def pixels(self, piece: Piece, forward: bool) -> np.ndarray:
        """(K, 2) int skeleton pixels of ``piece``, from u to v when ``forward`` else from v to u."""
        px = self.graph.edge_paths[piece.parent][piece.i0 : piece.i1 + 1]
        return px if forward else px[::-1]

    def piece_length(self, piece: Piece) -> float:
        """Arc length of a piece in graph units (mm or px)."""
        c = self.cum_length[piece.parent]
        return float(c[piece.i1] - c[piece.i0])


_CACHE: dict[int, tuple[weakref.ref, RoutingGraph]] = {}


def prepare(graph: VesselGraph) -> RoutingGraph:
    """The RoutingGraph of ``graph``, built on first use and cached while the graph object lives."""
    hit = _CACHE.get(id(graph))
    if hit is not None and hit[0]() is graph:
        return hit[1]
    routing = RoutingGraph(graph)
    _CACHE[id(graph)] = (weakref.ref(graph, lambda _ref, key=id(graph): _CACHE.pop(key, None)), routing)
    return routing


class SearchGraph:
    """Pieces and adjacency of a RoutingGraph after virtual splits at the snapped points.

    Attributes:
        routing: the RoutingGraph; ``pieces``: all pieces (index = piece id);
        adjacency: node -> list of (piece id, other node); virtual nodes are numbered from N.
        point_nodes: the node (key or virtual) of each snapped point, in the order given.
    """

    def __init__(self, routing: RoutingGraph, snaps: list[SnapPoint]) -> None:
        graph = routing.graph
        self.routing = routing
        self.pieces = [
            Piece(int(u), int(v), e, 0, len(graph.edge_paths[e]) - 1) for e, (u, v) in enumerate(graph.edges)
        ]
        self.num_nodes = graph.num_nodes
        self.point_nodes: list[int] = []
        cuts: dict[int, dict[int, int]] = {}
        for snap in snaps:
            if snap.node is not None:
                self.point_nodes.append(snap.node)
                continue
            at = cuts.setdefault(snap.edge, {})
            if snap.index not in at:
                at[snap.index] = self.num_nodes
                self.num_nodes += 1
            self.point_nodes.append(at[snap.index])
        dead = set(cuts)
        for e, at in cuts.items():
            u, v = (int(x) for x in graph.edges[e])
            marks = [(0, u)] + sorted(at.items()) + [(len(graph.edge_paths[e]) - 1, v)]
            for (i0, a), (i1, b) in zip(marks[:-1], marks[1:]):
                self.pieces.append(Piece(a, b, e, i0, i1))
        self.adjacency: list[list[tuple[int, int]]] = [[] for _ in range(self.num_nodes)]
        for p, piece in enumerate(self.pieces):
            if p < graph.num_edges and p in dead:
                continue
            self.adjacency[piece.u].append((p, piece.v))
            if piece.v != piece.u:
                self.adjacency[piece.v].append((p, piece.u))

    def group_of(self, node: int) -> int:
        """Group index of a node, -1 for virtual nodes and non-junctions."""
        return int(self.routing.node_group[node]) if node < len(self.routing.node_group) else -1

    def components(self) -> np.ndarray:
        """(num_nodes,) connected-component label of every node (a split point takes its edge's)."""
        labels = np.empty(self.num_nodes, dtype=np.int64)
        labels[: len(self.routing.component)] = self.routing.component
        for pc in self.pieces[self.routing.graph.num_edges :]:
            for n in (pc.u, pc.v):
                if n >= len(self.routing.component):
                    labels[n] = self.routing.component[self.routing.graph.edges[pc.parent, 0]]
        return labels


def _edge_components(graph: VesselGraph) -> np.ndarray:
    """(N,) connected-component label of every key node."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    e = graph.edges.reshape(-1, 2)
    mat = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(graph.num_nodes, graph.num_nodes))
    return connected_components(mat, directed=False)[1]
