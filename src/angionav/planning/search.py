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

    found = dijkstra([((-1, source, -1), 0.0)], neighbours, is_goal)
    if found is None:
        return None
    chain, cost = found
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
    return steps, cost
