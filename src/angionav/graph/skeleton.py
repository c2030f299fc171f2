"""Mask -> centreline: closing, skeletonisation, the skeleton's pixel graph, key-node tracing, spur pruning.

Skeleton pixels are linked by *m-adjacency* (mixed adjacency): two pixels are neighbours if they are
4-adjacent, or diagonal with no skeleton pixel 4-adjacent to both. This removes the three-pixel triangles
that plain 8-adjacency creates at every staircase step, so the degree of a pixel is its true number of
branches. Everything here is vectorised over skeleton pixels; the only Python loops run once per edge.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, depth_first_order
from skimage.morphology import skeletonize

from angionav.graph.types import ENDPOINT, JUNCTION, LOOP_ANCHOR

# 4 orthogonal offsets first, then the 4 diagonals (the order the m-adjacency test relies on).
OFFSETS = np.array([(-1, 0), (0, -1), (0, 1), (1, 0), (-1, -1), (-1, 1), (1, -1), (1, 1)])
_TINY_LOOP_PIXELS = 4  # a self-loop this short at a junction blob is part of the blob, not a vessel


def close_mask(mask: np.ndarray, radius: int = 1, shape: str = "disk") -> np.ndarray:
    """Morphological closing M(m; K) with a ``shape`` ("disk" | "square") element of radius ``radius`` px.

    Args:
        mask: (H, W) bool or {0, 1}.
    Returns:
        (H, W) bool closed mask (``radius`` 0 returns the mask unchanged).
    """
    m = np.asarray(mask).astype(np.uint8)
    if radius <= 0:
        return m.astype(bool)
    shapes = {"disk": cv2.MORPH_ELLIPSE, "square": cv2.MORPH_RECT}
    if shape not in shapes:
        raise ValueError(f"closing shape {shape!r} unknown; valid: {sorted(shapes)}")
    kernel = cv2.getStructuringElement(shapes[shape], (2 * radius + 1, 2 * radius + 1))
    # Pad so the closing cannot glue vessels to the image border (cv2 erodes against a 'max' border).
    pad = radius + 1
    padded = cv2.copyMakeBorder(m, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=0)
    closed = cv2.morphologyEx(padded, cv2.MORPH_CLOSE, kernel)
    return closed[pad:-pad, pad:-pad].astype(bool)


def skeleton_of(mask: np.ndarray) -> np.ndarray:
    """(H, W) bool one-pixel-wide centreline S(m~) of a (closed) mask (scikit-image, Zhang's method)."""
    return skeletonize(np.asarray(mask, dtype=bool))


@dataclass
class PixelGraph:
    """Skeleton pixels and their m-adjacency.

    Attributes:
        rc: (P, 2) int pixel coordinates (raster order).
        nbr: (P, 8) int index of the m-adjacent pixel in each of ``OFFSETS``, -1 where none.
        raw_nbr: (P, 8) int the same under plain 8-adjacency (used to merge junction blobs).
        degree: (P,) int number of m-adjacent skeleton pixels.
    """

    rc: np.ndarray
    nbr: np.ndarray
    raw_nbr: np.ndarray
    degree: np.ndarray


def pixel_graph(skel: np.ndarray) -> PixelGraph:
    """Build the m-adjacency of the skeleton pixels of ``skel`` ((H, W) bool); O(P) work."""
    h, w = skel.shape
    rc = np.argwhere(skel)
    idx = np.full((h + 2, w + 2), -1, dtype=np.int64)
    r, c = rc[:, 0] + 1, rc[:, 1] + 1
    idx[r, c] = np.arange(len(rc))
    raw = idx[r[:, None] + OFFSETS[:, 0], c[:, None] + OFFSETS[:, 1]]
    nbr = raw.copy()
    for j in range(4, 8):
        dr, dc = OFFSETS[j]
        blocked = (idx[r + dr, c] >= 0) | (idx[r, c + dc] >= 0)
        nbr[blocked, j] = -1
    return PixelGraph(rc=rc, nbr=nbr, raw_nbr=raw, degree=(nbr >= 0).sum(1))


@dataclass
class RawGraph:
    """Key nodes and edge paths traced on a skeleton, before features.

    ``edge_paths[e]`` runs from ``node_rc[u]`` to ``node_rc[v]``; ``edge_chain[e]`` holds the indices (into
    the PixelGraph) of the pixels that belong to the edge alone (not to a junction blob).
    """

    node_rc: np.ndarray
    node_kind: np.ndarray
    edges: np.ndarray
    edge_paths: list[np.ndarray]
    edge_chain: list[np.ndarray]
    node_pixels: np.ndarray  # (P,) node index of each key pixel, -1 for chain pixels


def _components(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Connected-component label of each of ``n`` vertices given undirected pairs (a, b)."""
    g = coo_matrix((np.ones(len(a), dtype=np.int8), (a, b)), shape=(n, n)).tocsr()
    return connected_components(g, directed=False)[1]


def trace_graph(pg: PixelGraph) -> RawGraph:
    """Key nodes (degree-1 endpoints, degree>=3 junction blobs, loop anchors) and the unique paths between them.

    Junction pixels that touch (8-adjacency) become one node placed at the blob pixel nearest its centroid.
    A closed ring with no key pixel gets a LOOP_ANCHOR node and a self-loop edge, so it is never dropped.
    """
    p = len(pg.rc)
    deg, nbr = pg.degree, pg.nbr
    is_key = deg != 2
    is_junc = deg >= 3
    node_of = np.full(p, -1, dtype=np.int64)

    # Junction blobs: components of junction pixels under 8-adjacency.
    jpix = np.flatnonzero(is_junc)
    jj, kk = np.nonzero(pg.raw_nbr[jpix] >= 0)
    other = pg.raw_nbr[jpix][jj, kk]
    keep = is_junc[other]
    local = np.full(p, -1, dtype=np.int64)
    local[jpix] = np.arange(len(jpix))
    blob = _components(len(jpix), jj[keep], local[other[keep]]) if len(jpix) else np.zeros(0, int)
    n_blob = int(blob.max()) + 1 if len(jpix) else 0
    # Representative pixel of each blob: the one nearest the blob's centroid.
    if n_blob:
        cnt = np.bincount(blob, minlength=n_blob)
        cen = np.stack([np.bincount(blob, pg.rc[jpix, k], n_blob) / cnt for k in (0, 1)], 1)
        d2 = ((pg.rc[jpix] - cen[blob]) ** 2).sum(1)
        order = np.lexsort((d2, blob))
        first = order[np.r_[0, np.flatnonzero(np.diff(blob[order])) + 1]]
        blob_rep = jpix[first]
    else:
        blob_rep = np.zeros(0, dtype=np.int64)
    epix = np.flatnonzero(deg <= 1)
    # Nodes in raster order of their representative pixel.
    reps = np.concatenate([epix, blob_rep])
    kinds = np.concatenate([np.full(len(epix), ENDPOINT), np.full(n_blob, JUNCTION)])
    rank = np.argsort(reps, kind="stable")
    new_id = np.empty(len(reps), dtype=np.int64)
    new_id[rank] = np.arange(len(reps))
    node_of[epix] = new_id[: len(epix)]
    node_of[jpix] = new_id[len(epix) + blob]
    node_pix = reps[rank]
    node_kind = list(kinds[rank])
    node_rc = [tuple(x) for x in pg.rc[node_pix]]

    edges: list[tuple[int, int]] = []
    paths: list[np.ndarray] = []
    chains: list[np.ndarray] = []

    def add_edge(u: int, v: int, pix: np.ndarray, chain: np.ndarray) -> None:
        """Edge u -> v through skeleton pixels ``pix`` (attach pixels included), padded to the node pixels."""
        pts = pg.rc[pix]
        head, tail = np.asarray(node_rc[u])[None], np.asarray(node_rc[v])[None]
        if not np.array_equal(pts[0], head[0]):
            pts = np.concatenate([head, pts])
        if not np.array_equal(pts[-1], tail[0]):
            pts = np.concatenate([pts, tail])
        if u == v and node_kind[u] == JUNCTION and len(pts) <= _TINY_LOOP_PIXELS:
            return
        edges.append((u, v))
        paths.append(pts)
        chains.append(chain)

    # Chains: runs of degree-2 pixels, each a simple path or a ring.
    cpix = np.flatnonzero(~is_key)
    if len(cpix):
        cl = np.full(p, -1, dtype=np.int64)
        cl[cpix] = np.arange(len(cpix))
        ci, cj = np.nonzero(nbr[cpix] >= 0)
        cn = nbr[cpix][ci, cj]
        ok = ~is_key[cn]
        a, b = ci[ok], cl[cn[ok]]
        nc = len(cpix)
        label = _components(nc, a, b)
        cdeg = np.bincount(a, minlength=nc)
        is_end = cdeg < 2
        n_lab = int(label.max()) + 1
        start = np.full(n_lab, -1, dtype=np.int64)
        ends = np.flatnonzero(is_end)
        start[label[ends[::-1]]] = ends[::-1]  # the lowest-index end of each path
        rings = start < 0
        first_pix = np.full(n_lab, nc, dtype=np.int64)
        np.minimum.at(first_pix, label, np.arange(nc))
        start[rings] = first_pix[rings]
        # One DFS from a virtual root linked to every chain start visits each chain in path order.
        root = nc
        g = coo_matrix(
            (np.ones(len(a) + n_lab, dtype=np.int8), (np.r_[a, np.full(n_lab, root)], np.r_[b, start])),
            shape=(nc + 1, nc + 1),
        ).tocsr()
        order = depth_first_order(g, root, directed=True, return_predecessors=False)[1:]
        cut = np.r_[0, np.flatnonzero(np.diff(label[order])) + 1, len(order)]
        for s, e in zip(cut[:-1], cut[1:]):
            run = cpix[order[s:e]]
            if rings[label[order[s]]]:
                # A ring with no key pixel: anchor it at its first pixel.
                anchor = len(node_rc)
                node_rc.append(tuple(pg.rc[run[0]]))
                node_kind.append(LOOP_ANCHOR)
                add_edge(anchor, anchor, np.r_[run, run[0]], run)
                continue
            ends_nb = [nbr[run[0]], nbr[run[-1]]]
            key_nb = [q[(q >= 0)] for q in ends_nb]
            key_nb = [q[is_key[q]] for q in key_nb]
            if len(run) == 1:
                pu, pv = key_nb[0][0], key_nb[0][-1]
            else:
                pu, pv = key_nb[0][0], key_nb[1][0]
            add_edge(int(node_of[pu]), int(node_of[pv]), np.r_[pu, run, pv], run)

    # Key pixels adjacent to key pixels of another node (1-pixel spurs, 2-pixel pieces).
    kpix = np.flatnonzero(is_key)
    ki, kj = np.nonzero(nbr[kpix] >= 0)
    kq = nbr[kpix][ki, kj]
    kp = kpix[ki]
    sel = is_key[kq] & (kp < kq) & (node_of[kp] != node_of[kq])
    for a_, b_ in zip(kp[sel], kq[sel]):
        chain = np.array([x for x in (a_, b_) if not is_junc[x]], dtype=np.int64)
        add_edge(int(node_of[a_]), int(node_of[b_]), np.r_[a_, b_], chain)

    return RawGraph(
        node_rc=np.asarray(node_rc, dtype=np.int64).reshape(-1, 2),
        node_kind=np.asarray(node_kind, dtype=np.int64),
        edges=np.asarray(edges, dtype=np.int64).reshape(-1, 2),
        edge_paths=paths,
        edge_chain=chains,
        node_pixels=node_of,
    )


def path_length_px(path: np.ndarray) -> float:
    """Arc length of a (K, 2) pixel path in pixels."""
    return float(np.hypot(*np.diff(path, axis=0).T).sum()) if len(path) > 1 else 0.0


def prune_spurs(skel: np.ndarray, min_length: float, max_passes: int = 8) -> tuple[np.ndarray, RawGraph, PixelGraph]:
    """Remove spurs: paths with an endpoint, arc length < ``min_length`` px and only degree-2 inner pixels.

    A spur is an edge from a degree-1 endpoint to a junction (or to another endpoint: an isolated short
    piece, which the same rule removes). The junction pixels stay; passes repeat until nothing changes,
    because removing a spur can leave a one-pixel stub of its junction blob.

    Returns:
        (pruned skeleton (H, W) bool, its traced RawGraph, its PixelGraph).
    """
    skel = skel.copy()
    for _ in range(max_passes):
        pg = pixel_graph(skel)
        raw = trace_graph(pg)
        kind = raw.node_kind
        if min_length <= 0:
            return skel, raw, pg
        drop: list[np.ndarray] = []
        for e, (u, v) in enumerate(raw.edges):
            if u != v and (kind[u] == ENDPOINT or kind[v] == ENDPOINT):
                if path_length_px(raw.edge_paths[e]) < min_length:
                    drop.append(raw.edge_chain[e])
        lonely = np.setdiff1d(np.flatnonzero(kind == ENDPOINT), raw.edges.ravel())
        if len(lonely):  # isolated single pixels: a path of length 0
            drop.append(np.flatnonzero(np.isin(raw.node_pixels, lonely)))
        if not drop:
            return skel, raw, pg
        gone = pg.rc[np.concatenate(drop)]
        skel[gone[:, 0], gone[:, 1]] = False
    pg = pixel_graph(skel)
    return skel, trace_graph(pg), pg
