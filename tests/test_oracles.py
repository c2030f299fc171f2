"""Hand-written pieces checked against independent implementations: torchvision's and timm's
squeeze-excitation and timm's coordinate attention with copied weights, the closed-form Wilson interval
beside scipy's, networkx shortest-path lengths beside the planners' search, and torchmetrics' Hausdorff
distance and a scipy HD95 beside the project's (MONAI's) HD95."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from angionav.evaluation.metrics import hausdorff, hd95
from angionav.evaluation.tables import wilson_interval
from angionav.planning.search import node_search
from angionav.segmentation.blocks import CoordAttention, SqueezeExcitation


def _ours(channels: int = 32, reduction: int = 8) -> SqueezeExcitation:
    torch.manual_seed(0)
    se = SqueezeExcitation(channels, reduction).eval()
    for p in se.parameters():  # non-trivial biases too
        torch.nn.init.normal_(p, std=0.5)
    return se


def test_se_equals_torchvision_squeeze_excitation_with_copied_weights():
    from torchvision.ops import SqueezeExcitation as TVSqueezeExcitation

    ours = _ours()
    ref = TVSqueezeExcitation(32, 4).eval()
    ref.fc1.load_state_dict(ours.fc[0].state_dict())
    ref.fc2.load_state_dict(ours.fc[2].state_dict())
    x = torch.randn(2, 32, 9, 7)
    torch.testing.assert_close(ours(x), ref(x), rtol=1e-5, atol=1e-6)


def test_se_equals_timm_se_module_with_copied_weights():
    timm_layers = pytest.importorskip("timm.layers")
    ours = _ours()
    ref = timm_layers.SEModule(32, rd_channels=4).eval()
    ref.fc1.load_state_dict(ours.fc[0].state_dict())
    ref.fc2.load_state_dict(ours.fc[2].state_dict())
    x = torch.randn(2, 32, 5, 11)
    torch.testing.assert_close(ours(x), ref(x), rtol=1e-5, atol=1e-6)


def _wilson_closed_form(k: int, n: int, z: float) -> tuple[float, float]:
    p, z2 = k / n, z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


@pytest.mark.parametrize("n", [1, 7, 20, 113])
@pytest.mark.parametrize("z", [1.0, 1.96, 2.576])
def test_wilson_interval_matches_the_closed_form(n, z):
    for k in range(n + 1):
        assert wilson_interval(k, n, z) == pytest.approx(_wilson_closed_form(k, n, z), abs=1e-9)


def test_coord_attention_equals_timm_coord_attn_with_copied_weights():
    coord_attn = pytest.importorskip("timm.layers.coord_attn")
    torch.manual_seed(1)
    ours = CoordAttention(64, reduction=8)  # mid = 8
    for p in ours.parameters():
        torch.nn.init.normal_(p, std=0.5)
    bn = ours.squeeze[1]
    bn.running_mean.normal_(0.0, 0.3)
    bn.running_var.uniform_(0.5, 2.0)
    ours.eval()
    # bias=True gives timm's gate convs biases as ours have; its squeeze conv's bias is zeroed (ours has none).
    ref = coord_attn.CoordAttn(64, rd_channels=8, bias=True).eval()
    with torch.no_grad():
        ref.conv1.weight.copy_(ours.squeeze[0].weight)
        ref.conv1.bias.zero_()
    ref.bn1.load_state_dict(bn.state_dict())
    ref.conv_h.load_state_dict(ours.gate_h.state_dict())
    ref.conv_w.load_state_dict(ours.gate_w.state_dict())
    x = torch.randn(2, 64, 12, 9)  # H != W: a swapped axis would not even broadcast
    torch.testing.assert_close(ours(x), ref(x), rtol=1e-5, atol=1e-6)


def _random_multigraph(rng: np.random.Generator, n: int, m: int):
    """Random undirected multigraph (parallel edges and self-loops allowed) with random piece costs."""
    edges = [tuple(int(v) for v in rng.integers(0, n, 2)) for _ in range(m)]
    costs = rng.uniform(0.1, 10.0, m)
    adjacency = [[] for _ in range(n)]
    for p, (u, v) in enumerate(edges):
        adjacency[u].append((p, v))
        if v != u:
            adjacency[v].append((p, u))
    return SimpleNamespace(pieces=edges, adjacency=adjacency), edges, costs


@pytest.mark.parametrize("seed", range(5))
def test_node_search_lengths_equal_networkx_dijkstra(seed):
    nx = pytest.importorskip("networkx")
    rng = np.random.default_rng(seed)
    sg, edges, costs = _random_multigraph(rng, n=12, m=20)
    g = nx.MultiGraph()
    g.add_nodes_from(range(12))
    for p, (u, v) in enumerate(edges):
        g.add_edge(u, v, key=p, weight=float(costs[p]))
    reach = dict(nx.all_pairs_dijkstra_path_length(g, weight="weight"))
    for s in range(12):
        for t in range(12):
            found = node_search(sg, s, t, lambda p: float(costs[p]))
            if t not in reach[s]:
                assert found is None, (s, t)
                continue
            steps, cost = found
            assert cost == pytest.approx(reach[s][t], rel=1e-12), (s, t)
            # the route is a walk from s to t over existing pieces whose costs sum to the length
            assert [st[1] for st in steps[:1]] == ([s] if steps else [])
            assert (steps[-1][2] if steps else s) == t
            for (p, a, b), nxt in zip(steps, steps[1:] + [None]):
                assert {a, b} == set(edges[p])
                assert nxt is None or nxt[1] == b
            assert sum(costs[p] for p, _, _ in steps) == pytest.approx(cost)


def test_node_search_on_a_phantom_vessel_graph_equals_networkx():
    nx = pytest.importorskip("networkx")
    from angionav.data.phantom import generate_phantom
    from angionav.graph import build_vessel_graph
    from angionav.planning.routing_graph import SearchGraph, prepare

    graph = build_vessel_graph(generate_phantom(3, {"size": 128}).mask, min_spur_length=4)
    assert graph.num_edges >= 5  # a tree with branches, not a single segment
    sg = SearchGraph(prepare(graph), [])
    length = graph.edge_features["length"]
    g = nx.MultiGraph()
    g.add_nodes_from(range(graph.num_nodes))
    for e, (u, v) in enumerate(graph.edges):
        g.add_edge(int(u), int(v), key=e, weight=float(length[e]))
    source = int(np.flatnonzero(graph.degree() == 1)[0])
    reach = nx.single_source_dijkstra_path_length(g, source, weight="weight")
    for t in range(graph.num_nodes):
        found = node_search(sg, source, t, lambda p: float(length[sg.pieces[p].parent]))
        if t in reach:
            assert found is not None and found[1] == pytest.approx(reach[t], rel=1e-12), t
        else:
            assert found is None, t


def _masks(seed: int, shape=(48, 56)) -> tuple[np.ndarray, np.ndarray]:
    """Two overlapping blobby masks (random discs), different enough for HD95 < HD."""
    rng = np.random.default_rng(seed)
    rr, cc = np.mgrid[: shape[0], : shape[1]]
    out = []
    for _ in range(2):
        m = np.zeros(shape, bool)
        for _ in range(4):
            r0, c0, rad = rng.uniform(8, shape[0] - 8), rng.uniform(8, shape[1] - 8), rng.uniform(3, 8)
            m |= (rr - r0) ** 2 + (cc - c0) ** 2 <= rad**2
        out.append(m)
    return out[0], out[1]


def _hausdorff_scipy(pred, gt, percentile, spacing):
    """Boundary = mask minus its 4-connected erosion; symmetric max of each direction's percentile."""
    from scipy import ndimage as ndi

    def edge(m):
        return m & ~ndi.binary_erosion(m)

    ep, eg = edge(pred), edge(gt)
    d_pg = ndi.distance_transform_edt(~eg, sampling=spacing)[ep]
    d_gp = ndi.distance_transform_edt(~ep, sampling=spacing)[eg]
    if percentile is None:
        return max(d_pg.max(), d_gp.max())
    return max(np.percentile(d_pg, percentile), np.percentile(d_gp, percentile))


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("spacing", [(1.0, 1.0), (0.3, 0.5)])
def test_hd95_equals_an_independent_scipy_implementation(seed, spacing):
    pred, gt = _masks(seed)
    want = _hausdorff_scipy(pred, gt, 95.0, spacing)
    assert hd95(pred, gt, spacing) == pytest.approx(want, rel=1e-5)
    assert hausdorff(pred, gt, None, spacing) == pytest.approx(_hausdorff_scipy(pred, gt, None, spacing), rel=1e-5)


@pytest.mark.parametrize("seed", range(4))
def test_hausdorff_max_equals_torchmetrics(seed):
    tm = pytest.importorskip("torchmetrics.functional.segmentation")
    # Square on purpose: torchmetrics 1.9's own distance transform mis-indexes non-square images (wrong
    # values, or an IndexError when H > W); the scipy oracle above covers non-square images and spacing.
    pred, gt = _masks(seed, (48, 48))
    ref = tm.hausdorff_distance(
        torch.from_numpy(pred)[None, None].long(),
        torch.from_numpy(gt)[None, None].long(),
        num_classes=1,
        include_background=True,
        input_format="one-hot",
    )
    assert hausdorff(pred, gt, percentile=None) == pytest.approx(float(ref.item()), rel=1e-5)
    assert hd95(pred, gt) <= float(ref.item()) + 1e-9
