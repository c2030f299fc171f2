"""Spur pruning on the traced graph: a path is removed if its arc length is below L_min and every inner
pixel has degree 2 (an endpoint branch), then the graph is repaired where the spurs were.

Pruning edits the traced graph instead of tracing the pruned skeleton again: a junction left with two
branches joins them into one edge (or becomes a loop anchor when they are one loop), a junction left with
one branch becomes that branch's endpoint, and one left with none disappears. Passes repeat because a
junction turned endpoint can make its remaining short edge a spur.
"""

from __future__ import annotations

import numpy as np

from angionav.graph.skeleton import RawGraph, path_lengths_px, pixel_graph, trace_graph
from angionav.graph.types import ENDPOINT, JUNCTION, LOOP_ANCHOR


def prune_spurs(
    skel: np.ndarray, min_length: float, max_passes: int = 8
) -> tuple[np.ndarray, RawGraph, dict[str, int]]:
    """Trace ``skel`` ((H, W) bool) and prune spurs shorter than ``min_length`` px.

    Isolated pieces shorter than ``min_length`` (two endpoints) and isolated pixels fall under the same
    rule and are removed. Returns the pruned skeleton, its graph and the counts of what was removed
    (``spurs``, ``pieces``, ``pixels``).
    """
    pg = pixel_graph(skel)
    raw = trace_graph(pg)
    counts = {"spurs": 0, "pieces": 0, "pixels": 0}
    if min_length <= 0 or len(raw.node_kind) == 0:
        return skel, raw, counts
    kind = raw.node_kind.copy()
    edges = raw.edges.copy()
    paths, pixels = list(raw.edge_paths), list(raw.edge_pixels)
    n_nodes = len(kind)
    node_alive = np.ones(n_nodes, bool)
    edge_alive = np.ones(len(edges), bool)
    pixel_alive = np.ones(len(pg.flat), bool)
    blob_of = raw.node_pixels  # key pixel -> node; -1 on chains
    lengths = path_lengths_px(paths)
    for _ in range(max_passes):
        ends = edges[edge_alive]
        deg = np.bincount(ends.ravel(), minlength=n_nodes)
        endpoint = kind == ENDPOINT
        spur = edge_alive & (edges[:, 0] != edges[:, 1]) & (endpoint[edges[:, 0]] | endpoint[edges[:, 1]])
        spur &= lengths < min_length
        lonely = np.flatnonzero(node_alive & endpoint & (deg == 0))
        if not spur.any() and not len(lonely):
            break
        touched = set()
        dead = list(lonely)
        both_ends = endpoint[edges[:, 0]] & endpoint[edges[:, 1]]
        counts["pixels"] += len(lonely)
        counts["pieces"] += int((spur & both_ends).sum())
        counts["spurs"] += int((spur & ~both_ends).sum())
        for e in np.flatnonzero(spur):
            owner = blob_of[pixels[e]]
            stays = (owner >= 0) & (kind[np.maximum(owner, 0)] == JUNCTION)  # the junction it hangs on
            pixel_alive[pixels[e][~stays]] = False
            edge_alive[e] = False
            for nd in edges[e]:
                if kind[nd] == ENDPOINT:
                    dead.append(nd)
                else:
                    touched.add(int(nd))
        node_alive[dead] = False
        pixel_alive[np.isin(blob_of, dead)] = False  # a former junction's blob, now a pruned endpoint
        for j in sorted(touched):
            _repair(j, kind, edges, paths, pixels, lengths, node_alive, edge_alive, pixel_alive, blob_of)
    out = np.zeros(skel.shape, bool)
    out.ravel()[pg.flat[pixel_alive]] = True
    return out, _compact(raw, kind, edges, paths, pixels, node_alive, edge_alive), counts


def _repair(j, kind, edges, paths, pixels, lengths, node_alive, edge_alive, pixel_alive, blob_of) -> None:
    """Fix junction node ``j`` after some of its branches were pruned (see module docstring)."""
    inc = np.flatnonzero(edge_alive & ((edges[:, 0] == j) | (edges[:, 1] == j)))
    deg = int((edges[inc] == j).sum())
    if deg >= 3:
        return
    blob = np.flatnonzero(blob_of == j)
    if deg == 0:
        node_alive[j] = False
        pixel_alive[blob] = False
        return
    if deg == 1:
        kind[j] = ENDPOINT
        keep = pixels[inc[0]]
    elif len(inc) == 1:  # one self-loop: a ring hanging on a vanished junction
        kind[j] = LOOP_ANCHOR
        keep = pixels[inc[0]]
    else:
        a, b = inc
        pa, xa = (paths[a], pixels[a]) if edges[a, 1] == j else (paths[a][::-1], pixels[a][::-1])
        pb, xb = (paths[b], pixels[b]) if edges[b, 0] == j else (paths[b][::-1], pixels[b][::-1])
        ua = edges[a, 0] if edges[a, 1] == j else edges[a, 1]
        vb = edges[b, 1] if edges[b, 0] == j else edges[b, 0]
        paths[a], pixels[a] = np.concatenate([pa, pb[1:]]), np.concatenate([xa, xb[1:]])
        edges[a] = (ua, vb)
        lengths[a] = lengths[a] + lengths[b]
        edge_alive[b] = False
        node_alive[j] = False
        keep = pixels[a]
    pixel_alive[np.setdiff1d(blob, keep)] = False  # blob pixels that only served the pruned spurs


def _compact(raw: RawGraph, kind, edges, paths, pixels, node_alive, edge_alive) -> RawGraph:
    """Drop dead nodes and edges and renumber."""
    new_id = np.cumsum(node_alive) - 1
    keep = np.flatnonzero(edge_alive)
    node_of = np.where(raw.node_pixels >= 0, new_id[np.maximum(raw.node_pixels, 0)], -1)
    node_of[(raw.node_pixels >= 0) & ~node_alive[np.maximum(raw.node_pixels, 0)]] = -1
    return RawGraph(
        node_rc=raw.node_rc[node_alive],
        node_kind=kind[node_alive],
        edges=new_id[edges[keep]].reshape(-1, 2),
        edge_paths=[paths[e] for e in keep],
        edge_pixels=[pixels[e] for e in keep],
        node_pixels=node_of,
    )
