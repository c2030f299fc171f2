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
from scipy.sparse import coo_matrix, csr_matrix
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
    m = (np.asarray(mask) != 0).astype(np.uint8)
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
    return np.ascontiguousarray(closed[pad:-pad, pad:-pad]).view(bool)  # {0, 1} bytes read as bool


PEEL_WIDE_RADIUS_PX = 3
"""``peel_rim`` acts only on wide vessels: the parts of the mask a disk of this radius (px) fits in."""


def peel_rim(mask: np.ndarray, width_px: float) -> np.ndarray:
    """The mask without the outer rim (pixels at most ``width_px`` from its edge) of its wide vessels.

    Where a thin vessel runs a pixel or two beside a wider one, the closing joins them into one band and its
    skeleton runs between the two. Peeling the rim of the wide vessel (its pixels that a disk of radius
    ``PEEL_WIDE_RADIUS_PX`` inside the mask covers: the mask's opening by that disk) widens the gap, so the
    closing leaves them apart and each keeps a centreline of its own. Thin vessels keep every pixel, and so do
    the rim pixels next to them, so a thin branch stays on its wide parent. ``width_px`` 0 returns the mask as
    it is.
    """
    m = np.asarray(mask) != 0
    if width_px <= 0 or not m.any():
        return m
    pad = PEEL_WIDE_RADIUS_PX + 1
    padded = cv2.copyMakeBorder(m.view(np.uint8), pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=0)
    depth = cv2.distanceTransform(padded, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    side = 2 * PEEL_WIDE_RADIUS_PX + 1
    wide = cv2.morphologyEx(padded, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (side, side)))
    thin = cv2.dilate(padded & (wide == 0), np.ones((3, 3), np.uint8))  # a thin vessel's root keeps its rim
    rim = (depth <= width_px) & (wide != 0) & (thin == 0)
    return m & ~rim[pad:-pad, pad:-pad]


def _pieces(mask: np.ndarray) -> tuple[int, np.ndarray]:
    n, labels = cv2.connectedComponents(np.ascontiguousarray(mask).view(np.uint8), connectivity=8)
    return n - 1, labels


def traced_mask(mask: np.ndarray, closing_radius: int, closing_shape: str, peel_px: float) -> np.ndarray:
    """The mask the skeleton is traced on: its closing, without the rim ``peel_rim`` peels (``peel_px`` > 0).

    The peel never parts what the closing of the whole mask joins: where the closed, peeled mask has more pieces
    (a narrow neck, a thin vessel joined to the tree only across a gap the closing bridges beside a wide one),
    the peeled pixels near two of its pieces (within the widest gap the peel can open) go back, until the pieces
    are as many as without it. Computed on the mask's bounding box (the closing cannot leave it).
    """
    m = np.asarray(mask) != 0
    if peel_px <= 0:
        return close_mask(m, closing_radius, closing_shape)
    out = np.zeros(m.shape, dtype=bool)
    c0, r0, w, h = cv2.boundingRect(m.view(np.uint8) if m.flags.c_contiguous else m.astype(np.uint8))
    if w == 0 or h == 0:
        return out
    half = 2 * max(int(closing_radius), 0) + int(np.ceil(peel_px))  # the widest gap the peel can open there
    crop = np.pad(m[r0 : r0 + h, c0 : c0 + w], half + 1)
    rim = crop & ~peel_rim(crop, peel_px)
    traced = close_mask(crop & ~rim, closing_radius, closing_shape)
    wanted, _ = _pieces(close_mask(crop, closing_radius, closing_shape))
    box = np.ones((2 * half + 1, 2 * half + 1), np.uint8)
    for _ in range(4):
        n, labels = _pieces(traced)
        if n <= wanted:
            break
        lab = labels.astype(np.float32)
        high = cv2.dilate(lab, box)
        low = cv2.erode(np.where(traced, lab, np.float32(n + 1)), box)
        back = rim & (high > low) & (low > 0)
        if not back.any():
            break
        rim &= ~back
        traced = close_mask(crop & ~rim, closing_radius, closing_shape)
    out[r0 : r0 + h, c0 : c0 + w] = traced[half + 1 : half + 1 + h, half + 1 : half + 1 + w]
    return out


def skeleton_of(mask: np.ndarray) -> np.ndarray:
    """(H, W) bool one-pixel-wide centreline S(m~) of a (closed) mask (scikit-image, Zhang's method).

    Thinning is local, so it runs on the mask's bounding box (plus a 1 px zero border) and gives the
    same skeleton as the full image at a fraction of the cost.
    """
    m = np.asarray(mask, dtype=bool)
    out = np.zeros(m.shape, dtype=bool)
    c0, r0, w, h = cv2.boundingRect(m.view(np.uint8) if m.flags.c_contiguous else m.astype(np.uint8))
    if w == 0 or h == 0:
        return out
    out[r0 : r0 + h, c0 : c0 + w] = skeletonize(np.pad(m[r0 : r0 + h, c0 : c0 + w], 1))[1:-1, 1:-1]
    return out


@dataclass
class PixelGraph:
    """Skeleton pixels and their m-adjacency.

    Attributes:
        shape: (H, W) of the skeleton image.
        flat: (P,) int raster index (row * W + col) of each skeleton pixel, increasing.
        rc: (P, 2) int pixel coordinates.
        nbr: (P, 8) int index of the m-adjacent pixel in each of ``OFFSETS``, -1 where none.
        raw_nbr: (P, 8) int the same under plain 8-adjacency (used to merge junction blobs).
        degree: (P,) int number of m-adjacent skeleton pixels.
    """

    shape: tuple[int, int]
    flat: np.ndarray
    rc: np.ndarray
    nbr: np.ndarray
    raw_nbr: np.ndarray
    degree: np.ndarray


# For each diagonal offset, the two orthogonal offsets whose pixels would block it.
_BLOCKERS = (np.array([0, 0, 3, 3]), np.array([1, 2, 1, 2]))


def pixel_graph(
    skel: np.ndarray | None = None, flat: np.ndarray | None = None, shape: tuple[int, int] | None = None
) -> PixelGraph:
    """m-adjacency of the skeleton pixels, from an (H, W) bool image or raster indices ``flat`` + ``shape``."""
    if skel is not None:
        shape = skel.shape
        flat = np.flatnonzero(skel)
    h, w = shape
    r, c = np.divmod(flat, w)
    # Neighbour lookup by binary search in the sorted padded raster indices: no image-sized array.
    pos = (r + 1) * (w + 2) + c + 1
    want = pos[:, None] + (OFFSETS[:, 0] * (w + 2) + OFFSETS[:, 1])[None, :]
    at = np.minimum(np.searchsorted(pos, want), max(len(pos) - 1, 0))
    raw = np.where(pos[at] == want, at, -1) if len(pos) else np.zeros((0, 8), np.int64)
    nbr = raw.copy()
    orth = raw[:, :4] >= 0
    diag = nbr[:, 4:]
    diag[orth[:, _BLOCKERS[0]] | orth[:, _BLOCKERS[1]]] = -1
    return PixelGraph(shape=(h, w), flat=flat, rc=np.stack([r, c], 1), nbr=nbr, raw_nbr=raw, degree=(nbr >= 0).sum(1))


@dataclass
class RawGraph:
    """Key nodes and edge paths traced on a skeleton, before features.

    ``edge_paths[e]`` runs from ``node_rc[u]`` to ``node_rc[v]``; ``edge_pixels[e]`` holds the same path as
    indices into the PixelGraph (a junction's representative pixel included).
    """

    node_rc: np.ndarray
    node_kind: np.ndarray
    edges: np.ndarray
    edge_paths: list[np.ndarray]
    edge_pixels: list[np.ndarray]
    node_pixels: np.ndarray  # (P,) node index of each key pixel, -1 for chain pixels


def _components(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Connected-component label of each of ``n`` vertices given undirected pairs (a, b)."""
    g = coo_matrix((np.ones(len(a), dtype=np.int8), (a, b)), shape=(n, n)).tocsr()
    return connected_components(g, directed=False)[1]


def small_components(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Component labels 0..C-1 of ``n`` vertices joined by pairs (a, b), numbered by smallest member.

    Min-label propagation: cheap when components have a small diameter (junction blobs, clusters).
    """
    label = np.arange(n)
    while len(a):
        new = label.copy()
        np.minimum.at(new, a, label[b])
        np.minimum.at(new, b, label[a])
        new = new[new]  # pointer jumping halves the remaining distance
        if np.array_equal(new, label):
            break
        label = new
    return np.unique(label, return_inverse=True)[1]


def _chain_runs(pg: PixelGraph, is_key: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Order the degree-2 pixels into runs (simple paths between key pixels, or rings).

    One depth-first search from a virtual root linked to every path end visits each path in order;
    rings (no end) are picked up by a second search from one pixel of each.

    Returns:
        (order (C,) pixel indices run after run, run_start (R,) offsets into order, is_ring (R,) bool).
    """
    cpix = np.flatnonzero(~is_key)
    nc = len(cpix)
    if nc == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, bool)
    cl = np.full(len(is_key), -1, dtype=np.int64)
    cl[cpix] = np.arange(nc)
    sub = pg.nbr[cpix]
    ci, cj = np.nonzero(sub >= 0)
    cn = sub[ci, cj]
    ok = ~is_key[cn]
    a, b = ci[ok], cl[cn[ok]]
    cdeg = np.bincount(a, minlength=nc)
    ends = np.flatnonzero(cdeg < 2)
    root = nc
    # CSR straight from the neighbour table (rows ``a`` are already sorted); the root's row links the ends.
    indptr = np.concatenate([[0], np.cumsum(cdeg), [len(a) + len(ends)]])
    g = csr_matrix(
        (np.ones(len(a) + len(ends), dtype=np.int8), np.concatenate([b, ends]), indptr), shape=(nc + 1, nc + 1)
    )
    order, pred = depth_first_order(g, root, directed=True, return_predecessors=True)
    order = order[1:]
    starts = [np.flatnonzero(pred[order] == root)]
    ring = [np.zeros(len(starts[0]), bool)]
    if len(order) < nc:  # rings: components with no end
        left = np.ones(nc, bool)
        left[order] = False
        keep = left[a] & left[b]
        lab = _components(nc, a[keep], b[keep])
        firsts = _first_per_label(np.flatnonzero(left), lab)
        g2 = coo_matrix(
            (
                np.ones(int(keep.sum()) + len(firsts), dtype=np.int8),
                (np.concatenate([a[keep], np.full(len(firsts), root)]), np.concatenate([b[keep], firsts])),
            ),
            shape=(nc + 1, nc + 1),
        ).tocsr()
        o2, p2 = depth_first_order(g2, root, directed=True, return_predecessors=True)
        o2 = o2[1:]
        starts.append(len(order) + np.flatnonzero(p2[o2] == root))
        ring.append(np.ones(len(starts[-1]), bool))
        order = np.concatenate([order, o2])
    return cpix[order], np.concatenate(starts), np.concatenate(ring)


def _first_per_label(items: np.ndarray, label: np.ndarray) -> np.ndarray:
    """The smallest of ``items`` in each component of ``label``."""
    lab = label[items]
    o = np.lexsort((items, lab))
    return items[o][np.concatenate([[True], lab[o][1:] != lab[o][:-1]])]


def trace_graph(pg: PixelGraph) -> RawGraph:
    """Key nodes (degree-1 endpoints, degree>=3 junction blobs, loop anchors) and the unique paths between them.

    Junction pixels that touch (8-adjacency) become one node placed at the blob pixel nearest its centroid.
    A closed ring with no key pixel gets a LOOP_ANCHOR node and a self-loop edge, so it is never dropped.
    """
    p = len(pg.flat)
    deg, nbr = pg.degree, pg.nbr
    is_key = deg != 2
    is_junc = deg >= 3

    # Junction blobs: components of junction pixels under 8-adjacency. Blobs are a few pixels across,
    # so propagating the smallest label over junction neighbours converges in a couple of sweeps.
    jpix = np.flatnonzero(is_junc)
    jsub = pg.raw_nbr[jpix]
    local = np.full(p + 1, -1, dtype=np.int64)  # index p: the "no neighbour" slot
    local[jpix] = np.arange(len(jpix))
    jnb = local[np.where(jsub >= 0, jsub, p)]  # (J, 8) local index of junction neighbours, -1 none
    blob = np.arange(len(jpix))
    if (jnb >= 0).any():
        while True:
            cand = np.where(jnb >= 0, blob[np.maximum(jnb, 0)], len(jpix)).min(1)
            new = np.minimum(blob, cand)
            if np.array_equal(new, blob):
                break
            blob = new
        _, blob = np.unique(blob, return_inverse=True)
    n_blob = int(blob.max()) + 1 if len(jpix) else 0
    blob_rep = jpix
    if n_blob < len(jpix):  # representative: the blob pixel nearest the blob's centroid
        cnt = np.bincount(blob, minlength=n_blob)
        cen = np.stack([np.bincount(blob, pg.rc[jpix, k], n_blob) / cnt for k in (0, 1)], 1)
        d2 = ((pg.rc[jpix] - cen[blob]) ** 2).sum(1)
        order = np.lexsort((d2, blob))
        blob_rep = jpix[order[np.concatenate([[True], blob[order][1:] != blob[order][:-1]])]]
    epix = np.flatnonzero(deg <= 1)
    reps = np.concatenate([epix, blob_rep])
    kinds = np.concatenate([np.full(len(epix), ENDPOINT), np.full(n_blob, JUNCTION)])
    rank = np.argsort(reps, kind="stable")  # nodes in raster order of their representative
    new_id = np.empty(len(reps), dtype=np.int64)
    new_id[rank] = np.arange(len(reps))
    node_of = np.full(p, -1, dtype=np.int64)
    node_of[epix] = new_id[: len(epix)]
    node_of[jpix] = new_id[len(epix) + blob]
    node_pix = reps[rank]
    node_kind = kinds[rank]

    # Chain runs -> edge bodies [attach_u, run..., attach_v] (rings: [run..., run[0]]), as pixel indices.
    order, run_start, is_ring = _chain_runs(pg, is_key)
    run_end = np.append(run_start[1:], len(order)) - 1
    n_ring = int(is_ring.sum())
    key_nb = np.where((nbr >= 0) & is_key[np.maximum(nbr, 0)], nbr, -1)
    path_runs = ~is_ring
    f, l = order[run_start[path_runs]], order[run_end[path_runs]]
    kf, kl = np.sort(key_nb[f], 1), np.sort(key_nb[l], 1)
    pu = kf[:, -1]
    pv = np.where(f == l, kf[:, -2], kl[:, -1])
    ring_first = order[run_start[is_ring]]
    ins_at = np.concatenate([np.stack([run_start[path_runs], run_end[path_runs] + 1], 1).ravel(), run_end[is_ring] + 1])
    ins_val = np.concatenate([np.stack([pu, pv], 1).ravel(), ring_first])
    body_len = np.where(is_ring, 1, 2) + run_end - run_start + 1
    # Key pixels m-adjacent to key pixels of another node (1-pixel spurs, 2-pixel pieces).
    kpix = np.flatnonzero(is_key)
    ksub = nbr[kpix]
    ki, kj = np.nonzero(ksub >= 0)
    kq = ksub[ki, kj]
    kp = kpix[ki]
    sel = is_key[kq] & (kp < kq) & (node_of[kp] != node_of[kq])
    kp, kq = kp[sel], kq[sel]
    # np.insert is stable for equal positions: a run's attach_v lands before the next run's attach_u.
    body = np.concatenate([np.insert(order, ins_at, ins_val), np.stack([kp, kq], 1).ravel()])
    body_len = np.concatenate([body_len, np.full(len(kp), 2)])  # runs: paths first, then rings
    anchors = len(node_pix) + np.arange(n_ring)
    node_pix = np.concatenate([node_pix, ring_first])
    node_kind = np.concatenate([node_kind, np.full(n_ring, LOOP_ANCHOR)])
    edges = np.concatenate(
        [
            np.stack([node_of[pu], node_of[pv]], 1),
            np.stack([anchors, anchors], 1),
            np.stack([node_of[kp], node_of[kq]], 1),
        ]
    ).astype(np.int64)
    # Start and end every path on its nodes' representative pixels.
    b_off = np.cumsum(body_len) - body_len
    hu, hv = node_pix[edges[:, 0]], node_pix[edges[:, 1]]
    add_head = body[b_off] != hu if len(edges) else np.zeros(0, bool)
    add_tail = body[b_off + body_len - 1] != hv if len(edges) else np.zeros(0, bool)
    at = np.stack([b_off, b_off + body_len], 1)
    val = np.stack([hu, hv], 1)
    use = np.stack([add_head, add_tail], 1)
    seq_all = np.insert(body, at[use], val[use])
    seq_len = body_len + add_head + add_tail
    seqs = np.split(seq_all, np.cumsum(seq_len)[:-1]) if len(edges) else []
    tiny = (edges[:, 0] == edges[:, 1]) & (node_kind[edges[:, 0]] == JUNCTION) & (seq_len <= _TINY_LOOP_PIXELS)
    keep = np.flatnonzero(~tiny)
    pixels = [seqs[k] for k in keep]
    rc_all = pg.rc[seq_all]
    paths = np.split(rc_all, np.cumsum(seq_len)[:-1]) if len(edges) else []
    return RawGraph(
        node_rc=pg.rc[node_pix].reshape(-1, 2),
        node_kind=node_kind.astype(np.int64),
        edges=edges[keep].reshape(-1, 2),
        edge_paths=[paths[k] for k in keep],
        edge_pixels=pixels,
        node_pixels=node_of,
    )


def path_lengths_px(paths: list[np.ndarray]) -> np.ndarray:
    """(E,) arc length in pixels of each (K, 2) path."""
    if not paths:
        return np.zeros(0)
    sizes = np.array([len(x) for x in paths])
    pts = np.concatenate(paths)
    step = np.hypot(*np.diff(pts, axis=0).T.astype(float))
    eid = np.repeat(np.arange(len(paths)), sizes)
    return np.bincount(eid[1:], step * (eid[1:] == eid[:-1]), minlength=len(paths))
