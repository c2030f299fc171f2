"""Cross-check against skan on the same skeletons: phantom masks always, real ARCADE masks when present.

Unpruned, our graph and skan's must agree on endpoints, junctions (skan's adjacent junction pixels merged
into one blob, as we do), node degrees, edge counts and every branch length. Pruned, the differences must be
exactly those the spur rule predicts from skan's branch table.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage as ndi

from angionav.graph import ENDPOINT, JUNCTION, build_vessel_graph
from angionav.graph.skeleton import close_mask, skeleton_of

skan = pytest.importorskip("skan")
ARCADE = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "arcade"
L_MIN = 10.0


def phantom_masks() -> list[tuple[str, np.ndarray]]:
    """Four phantom masks (256 px, crossings and bifurcations): the check needs no data set."""
    from angionav.data.phantom import generate_phantom

    return [(f"phantom:{seed}", generate_phantom(seed, {"size": 256}).mask) for seed in range(4)]


def arcade_masks(count: int = 8) -> list[tuple[str, np.ndarray]]:
    """The first ``count`` ARCADE val masks (skips when the data set is absent)."""
    if not (ARCADE / "syntax" / "val").is_dir():
        pytest.skip("ARCADE is absent (../shared/data/arcade); the phantom cases still run")
    from angionav.data.arcade import list_arcade_names, load_arcade_sample

    names = sorted(list_arcade_names(ARCADE, "val"), key=lambda s: (len(s), s))[:count]
    return [(n, load_arcade_sample(ARCADE, "val", n).mask) for n in names]


MASKS = [
    pytest.param(phantom_masks, id="phantom"),
    pytest.param(arcade_masks, id="arcade", marks=[pytest.mark.slow, pytest.mark.real_data]),
]


def skan_graph(skel: np.ndarray) -> dict:
    """skan's branches on ``skel`` with junction pixels merged into 8-connected blobs."""
    s = skan.Skeleton(skel)
    df = skan.summarize(s, separator="_")
    deg = s.degrees
    coords = s.coordinates.astype(int)
    jmask = np.zeros(skel.shape, bool)
    jmask[tuple(coords[deg >= 3].T)] = True
    blob_img, n_blob = ndi.label(jmask, np.ones((3, 3)))
    blob = blob_img[tuple(coords.T)]  # skan node id -> blob label (0: not a junction)
    src, dst = df["node_id_src"].to_numpy(), df["node_id_dst"].to_numpy()
    same_blob = (blob[src] > 0) & (blob[src] == blob[dst])  # skan links adjacent junction pixels
    ends = Counter(blob[src[~same_blob]]) + Counter(blob[dst[~same_blob]])
    return {
        "df": df[~same_blob],
        "deg1": int((deg == 1).sum()),
        "n_blob": n_blob,
        "blob": blob,
        "blob_degree": sorted(ends[b] for b in range(1, n_blob + 1)),
        "any_merged": bool(same_blob.any()),
    }


@pytest.mark.parametrize("masks", MASKS)
def test_unpruned_graph_matches_skan_exactly(masks) -> None:
    for name, mask in masks():
        g = build_vessel_graph(mask, min_spur_length=0)
        ref = skan_graph(skeleton_of(close_mask(mask, 1)))
        assert np.array_equal(g.skeleton, skeleton_of(close_mask(mask, 1))), name
        assert (g.node_kind == ENDPOINT).sum() == ref["deg1"], name
        assert (g.node_kind == JUNCTION).sum() == ref["n_blob"], name
        assert g.num_edges == len(ref["df"]), name
        junctions = np.flatnonzero(g.node_kind == JUNCTION)
        assert sorted(g.degree()[junctions].tolist()) == ref["blob_degree"], name
        if not ref["any_merged"]:  # without blobs our paths are skan's pixel for pixel
            np.testing.assert_allclose(
                np.sort(g.edge_features["length"]), np.sort(ref["df"]["branch_distance"].to_numpy()), atol=1e-9
            )


@pytest.mark.parametrize("masks", MASKS)
def test_pruned_graph_differs_from_skan_only_by_the_spurs(masks) -> None:
    for name, mask in masks():
        ref = skan_graph(skeleton_of(close_mask(mask, 1)))
        df, blob = ref["df"], ref["blob"]
        spur = (df["branch_type"] == 1) & (df["branch_distance"] < L_MIN)
        isolated = (df["branch_type"] == 0) & (df["branch_distance"] < L_MIN)
        src, dst = df["node_id_src"].to_numpy(), df["node_id_dst"].to_numpy()
        junction_end = np.where(blob[src] > 0, blob[src], blob[dst])
        total = Counter(blob[src]) + Counter(blob[dst])
        cut = Counter(junction_end[spur.to_numpy()])
        left = {b: total[b] - cut.get(b, 0) for b in range(1, ref["n_blob"] + 1)}
        # A junction left with one branch is that branch's endpoint; with two, its branches merge.
        expect_end = ref["deg1"] - int(spur.sum()) - 2 * int(isolated.sum()) + sum(v == 1 for v in left.values())
        expect_junc = sum(v >= 3 for v in left.values())
        expect_edges = len(df) - int(spur.sum()) - int(isolated.sum()) - sum(v == 2 for v in left.values())
        g = build_vessel_graph(mask, min_spur_length=L_MIN)
        got = ((g.node_kind == ENDPOINT).sum(), (g.node_kind == JUNCTION).sum(), g.num_edges)
        assert got == (expect_end, expect_junc, expect_edges), name
