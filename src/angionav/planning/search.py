"""Shortest-path searches over a SearchGraph, returning routes as directed pieces.

Two searches share one Dijkstra:

* ``node_search``: states are nodes and every piece is a free move (the paper's shortest path; bridges
  inside junction clusters are ordinary edges).
* ``transition_search``: states are (piece just traversed, node reached). At a junction group the route
  leaves by an external edge of the group, paying ``transition_cost(group, edge_in, edge_out)``, and walks
  the group's bridges implicitly. A cost of ``inf`` forbids that continuation, so a route can pass a
  crossing straight on and never switch vessel there.
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Callable, Hashable, Iterable

import numpy as np

from angionav.planning.routing_graph import SearchGraph

Step = tuple[int, int, int]
"""A directed piece (piece id, from node, to node)."""


def dijkstra(
    starts: Iterable[tuple[Hashable, float]],
    neighbours: Callable[[Hashable], Iterable[tuple[Hashable, float]]],
    is_goal: Callable[[Hashable], bool],
) -> tuple[list[Hashable], float] | None:
    """Generic Dijkstra from several start states with start costs.

    Returns:
        (states from a start to the first goal popped, total cost), or None when no goal is reachable.
    """
    tie = itertools.count()
    best: dict[Hashable, float] = {}
    parent: dict[Hashable, Hashable | None] = {}
    heap = []
    for s, c in starts:
        if c < best.get(s, np.inf):
            best[s], parent[s] = c, None
            heapq.heappush(heap, (c, next(tie), s))
    done = set()
    while heap:
        cost, _, state = heapq.heappop(heap)
        if state in done:
            continue
        done.add(state)
        if is_goal(state):
            chain = [state]
            while parent[chain[-1]] is not None:
                chain.append(parent[chain[-1]])
            return chain[::-1], cost
        for nxt, step in neighbours(state):
            new = cost + step
            if step < np.inf and new < best.get(nxt, np.inf):
                best[nxt], parent[nxt] = new, state
                heapq.heappush(heap, (new, next(tie), nxt))
    return None


def node_search(
    sg: SearchGraph, source: int, target: int, piece_cost: Callable[[int], float]
) -> tuple[list[Step], float] | None:
    """Cheapest node path from ``source`` to ``target`` with additive piece costs (all >= 0)."""
    costs = [piece_cost(p) for p in range(len(sg.pieces))]

    def neighbours(state):
        node = state[0]
        for p, other in sg.adjacency[node]:
            yield (other, p, node), costs[p]

    found = dijkstra([((source, -1, -1), 0.0)], neighbours, lambda s: s[0] == target)
    if found is None:
        return None
    chain, cost = found
    return [(s[1], s[2], s[0]) for s in chain[1:]], cost


def group_bridge_path(sg: SearchGraph, group: int, a: int, b: int) -> list[Step]:
    """Steps along a group's bridges from node ``a`` to node ``b`` (shortest by arc length)."""
    if a == b:
        return []
    grp = sg.routing.groups[group]
    inside = set(grp.nodes)
    internal = set(grp.internal_edges)

    def neighbours(state):
        node = state[0]
        for p, other in sg.adjacency[node]:
            if p in internal and other in inside:
                yield (other, p, node), sg.routing.piece_length(sg.pieces[p])

    found = dijkstra([((a, -1, -1), 0.0)], neighbours, lambda s: s[0] == b)
    if found is None:
        raise ValueError(f"junction group {group} is not connected by its bridges between nodes {a} and {b}")
    return [(s[1], s[2], s[0]) for s in found[0][1:]]


def _transition_moves(
    sg: SearchGraph,
    target: int,
    piece_cost: Callable[[int], float],
    transition_cost: Callable[[int, int, int], float],
):
    """(neighbours, is_goal) of the (piece, node) state space that ``transition_search`` walks."""
    parent_of = [pc.parent for pc in sg.pieces]
    costs = [piece_cost(p) for p in range(len(sg.pieces))]
    target_group = sg.group_of(target)
    external: dict[int, list[tuple[int, int, int]]] = {}  # group -> (piece, node in group, far node)

    def external_of(g: int) -> list[tuple[int, int, int]]:
        if g not in external:
            grp = sg.routing.groups[g]
            internal = set(grp.internal_edges)
            external[g] = [
                (p, n, other) for n in grp.nodes for p, other in sg.adjacency[n] if parent_of[p] not in internal
            ]
        return external[g]

    def leave(group, p_in):
        for p, n, far in external_of(group):
            # Never straight back into the edge just left (also not through the other end of a self-loop).
            if p == p_in or (p_in >= 0 and parent_of[p] == parent_of[p_in]):
                continue
            tc = 0.0 if p_in < 0 else transition_cost(group, parent_of[p_in], parent_of[p])
            yield (p, far, n), tc + costs[p]

    def neighbours(state):
        p_in, node, _ = state
        g = sg.group_of(node)
        if g >= 0:
            yield from leave(g, p_in)
            return
        for p, other in sg.adjacency[node]:
            if p != p_in:
                yield (p, other, node), costs[p]

    def is_goal(state):
        return state[1] == target or (target_group >= 0 and sg.group_of(state[1]) == target_group)

    return neighbours, is_goal


def _chain_steps(sg: SearchGraph, chain: list, target: int) -> list[Step]:
    """The directed pieces of a chain of (piece, node, entry) states, with the bridges walked in groups."""
    target_group = sg.group_of(target)
    steps: list[Step] = []
    for prev, state in zip(chain[:-1], chain[1:]):
        p, far, entry = state
        g = sg.group_of(prev[1])
        if g >= 0:
            steps += group_bridge_path(sg, g, prev[1], entry)
        steps.append((p, entry, far))
    last = chain[-1][1]
    if target_group >= 0 and last != target:
        steps += group_bridge_path(sg, target_group, last, target)
    return steps


def transition_search(
    sg: SearchGraph,
    source: int,
    target: int,
    piece_cost: Callable[[int], float],
    transition_cost: Callable[[int, int, int], float],
) -> tuple[list[Step], float] | None:
    """Cheapest route over (piece, node) states with costs on continuations through junction groups.

    ``transition_cost(group, edge_in, edge_out)`` takes original edge ids; a route that starts inside a
    group (source on a junction) pays no transition there.
    """
    neighbours, is_goal = _transition_moves(sg, target, piece_cost, transition_cost)
    found = dijkstra([((-1, source, -1), 0.0)], neighbours, is_goal)
    if found is None:
        return None
    chain, cost = found
    return _chain_steps(sg, chain, target), cost


def transition_search_k(
    sg: SearchGraph,
    source: int,
    target: int,
    piece_cost: Callable[[int], float],
    transition_cost: Callable[[int, int, int], float],
    k: int,
    max_states: int = 200_000,
) -> list[tuple[list[Step], float]]:
    """The ``k`` cheapest routes of ``transition_search``, cheapest first (Yen's loopless paths on the state
    graph, ``networkx.shortest_simple_paths``): routes differ in at least one state (a piece or a junction
    continuation); no state repeats within a route, a junction may be passed more than once.

    The first route has ``transition_search``'s cost (ties may order equal-cost routes differently).
    """
    import networkx as nx

    if k < 1:
        raise ValueError(f"k must be >= 1, got {k}")
    neighbours, is_goal = _transition_moves(sg, target, piece_cost, transition_cost)
    start, sink = (-1, source, -1), ("goal",)
    graph = nx.DiGraph()
    graph.add_node(start)
    frontier, seen = [start], {start}
    while frontier:
        state = frontier.pop()
        if is_goal(state):
            graph.add_edge(state, sink, weight=0.0)
            continue  # a route ends at its first goal state, as transition_search's
        for nxt, step in neighbours(state):
            if not step < np.inf:
                continue
            if not graph.has_edge(state, nxt) or graph[state][nxt]["weight"] > step:
                graph.add_edge(state, nxt, weight=float(step))
            if nxt not in seen:
                seen.add(nxt)
                frontier.append(nxt)
                if len(seen) > max_states:
                    raise ValueError(f"the state graph exceeds {max_states} states")
    if sink not in graph:
        return []
    routes = []
    for chain in itertools.islice(nx.shortest_simple_paths(graph, start, sink, weight="weight"), k):
        cost = float(sum(graph[a][b]["weight"] for a, b in zip(chain[:-1], chain[1:])))
        routes.append((_chain_steps(sg, chain[:-1], target), cost))
    return routes


def strand_search(
    sg: SearchGraph,
    source: int,
    target: int,
    piece_cost: Callable[[int], float],
    start: Callable[[int], Iterable[tuple[Hashable, float]]],
    move: Callable[[int, int, int, Hashable], Iterable[tuple[Hashable, float]]],
    accept: Callable[[Hashable], bool] | None = None,
) -> tuple[list[Step], float] | None:
    """Cheapest route over (piece, node, strand) states: ``transition_search`` with a label carried along.

    The label is what the route remembers of the vessel it follows (a vessel id for an oracle, or the edge where
    the current strand began). ``start(edge)`` gives the labels (with costs) of a route leaving the source along
    ``edge``; ``move(group, edge_in, edge_out, label)`` the labels (with costs) after passing from ``edge_in`` to
    ``edge_out`` at junction group ``group`` (-1 at a node outside any group); no label: that move is forbidden.
    ``accept(label)``: whether a route may end with that label (None: any).
    """
    parent_of = [pc.parent for pc in sg.pieces]
    target_group = sg.group_of(target)
    base, _ = _transition_moves(sg, target, piece_cost, lambda g, a, b: 0.0)  # its step cost: the piece's alone

    def neighbours(state):
        p_in, node, entry, label = state
        g = sg.group_of(node)
        for (p, far, n), piece in base((p_in, node, entry)):
            if p_in < 0:
                options = start(parent_of[p])
            else:
                options = move(g, parent_of[p_in], parent_of[p], label)
            for new, c in options:
                yield (p, far, n, new), c + piece

    def is_goal(state):
        at = state[1] == target or (target_group >= 0 and sg.group_of(state[1]) == target_group)
        return at and (accept is None or accept(state[3]))

    found = dijkstra([((-1, source, -1, None), 0.0)], neighbours, is_goal)
    if found is None:
        return None
    chain, cost = found
    return _chain_steps(sg, [s[:3] for s in chain], target), cost
