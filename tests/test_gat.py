"""GAT reasoner: the paper's equations with fixed weights, shapes, symmetry, and the GCN variant."""

from __future__ import annotations

import pytest
import torch
from torch_geometric.data import Batch

from angionav.graph.graph_data import VesselData
from angionav.reasoning.gat import BilinearEdgeScorer, GATReasoner, pair_features


def tiny_data(seed: int = 0) -> VesselData:
    """Star of 4 branches around a one-node group (node 0) plus a tail: 6 nodes, 5 undirected edges."""
    g = torch.Generator().manual_seed(seed)
    und = torch.tensor([[0, 1], [0, 2], [0, 3], [0, 4], [4, 5]])
    edge_attr = torch.rand(5, 3, generator=g) + 0.5
    return VesselData(
        x=torch.randn(6, 7, generator=g),
        pos=torch.tensor([[10.0, 10.0], [0.0, 10.0], [20.0, 10.0], [10.0, 0.0], [10.0, 20.0], [10.0, 30.0]]),
        edge_index=torch.cat([und.T, und.flip(1).T], dim=1),
        edge_attr=torch.cat([edge_attr, edge_attr]),
        edge_id=torch.arange(5).repeat(2),
        edge_nodes=und,
        group_index=torch.tensor([[0], [0]]),
        num_groups=1,
        transitions=torch.tensor([[0, a, b] for a in range(4) for b in range(a + 1, 4)]),
        num_nodes=6,
        feature_names=[f"f{k}" for k in range(7)],
        edge_feature_names=["length", "diameter", "turning_angle"],
        edge_y=torch.tensor([1, 1, 0, 1, -1]),
        transition_y=torch.tensor([1, 0, 0, 0, 0, 1]),
        node_y=torch.tensor([2, 0, 0, 0, 3, 0]),
    )


def test_bilinear_scorer_is_the_papers_equation_symmetrised():
    scorer = BilinearEdgeScorer(3)
    w = torch.tensor([[1.0, 2.0, 0.0], [0.0, -1.0, 0.5], [3.0, 0.0, 2.0]])
    with torch.no_grad():
        scorer.weight.copy_(w)
        scorer.bias.fill_(-0.25)
    hi, hj = torch.tensor([[1.0, 0.0, 2.0]]), torch.tensor([[0.5, 1.0, -1.0]])
    # phi_i^T W phi_j = 1*(1*0.5+2*1) + 2*(3*0.5+2*(-1)) = 2.5 - 1 = 1.5; phi_j^T W phi_i = 0.5*1 + 1*(0+1) + (-1)*(3+4) = -5.5
    expected = 0.5 * (1.5 + -5.5) - 0.25
    assert scorer(hi, hj).item() == pytest.approx(expected)
    assert scorer(hj, hi).item() == pytest.approx(expected)
    assert torch.sigmoid(scorer(hi, hj)).item() == pytest.approx(1 / (1 + torch.exp(torch.tensor(-expected)).item()))


def test_gat_layers_follow_the_paper_settings():
    net = GATReasoner(in_dim=7, hidden=8, heads=3, layers=2, negative_slope=0.2)
    first, last = net.convs
    assert first.heads == 3 and first.concat and first.negative_slope == 0.2
    assert not last.concat and last.in_channels == 24 and last.out_channels == 8


@pytest.mark.parametrize("conv", ["gat", "gcn"])
@pytest.mark.parametrize("layers", [1, 3])
def test_output_shapes_and_backward(conv, layers):
    net = GATReasoner(in_dim=-1, hidden=8, heads=2, layers=layers, conv=conv)
    data = tiny_data()
    out = net(data)
    assert out["edge_logit"].shape == (5,) and out["transition_logit"].shape == (6,)
    assert out["node_type_logit"].shape == (6, 4) and out["embedding"].shape == (6, 8)
    sum(v.sum() for v in out.values()).backward()
    assert not torch.isnan(out["transition_logit"]).any()
    assert all(p.grad is not None for p in net.parameters())


def test_edge_score_is_the_bilinear_of_the_two_end_embeddings():
    net = GATReasoner(in_dim=7, hidden=8, heads=2)
    net(tiny_data(1))
    net.eval()
    data = tiny_data()
    out = net(data)
    h = out["embedding"]
    for e, (u, v) in enumerate([[0, 1], [0, 2], [0, 3], [0, 4], [4, 5]]):
        assert out["edge_logit"][e].item() == pytest.approx(
            net.edge_scorer(h[u : u + 1], h[v : v + 1]).item(), abs=1e-6
        )


def test_transition_score_does_not_depend_on_pair_order():
    net = GATReasoner(in_dim=7, hidden=8, heads=2).eval()
    data = tiny_data()
    swapped = data.clone()
    swapped.transitions = data.transitions[:, [0, 2, 1]]
    torch.testing.assert_close(net(data)["transition_logit"], net(swapped)["transition_logit"])


def test_batched_graphs_score_like_single_graphs():
    net = GATReasoner(in_dim=7, hidden=8, heads=2).eval()
    a, b = tiny_data(0), tiny_data(1)
    batch = Batch.from_data_list([a, b])
    out = net(batch)
    torch.testing.assert_close(out["edge_logit"][5:], net(b)["edge_logit"])
    torch.testing.assert_close(out["transition_logit"][6:], net(b)["transition_logit"])


def test_pair_features_measure_the_turn_and_the_diameter_ratio():
    data = tiny_data()
    raw = data.edge_attr[:5]
    centre = data.pos[0:1].repeat(2, 1)
    # Edge 0 goes up to node 1, edge 1 down to node 2 (straight on: cos 1); edge 2 goes left (a right angle).
    feats = pair_features(
        data, torch.tensor([1, 1]), torch.tensor([2, 3]), centre, torch.tensor([0, 0]), torch.tensor([1, 2]), raw
    )
    assert feats[:, 0].tolist() == pytest.approx([1.0, 0.0], abs=1e-6)
    d = raw[:, 1]
    assert feats[:, 1].tolist() == pytest.approx(
        [abs(float(torch.log(d[0] / d[1]))), abs(float(torch.log(d[0] / d[2])))]
    )


def test_unknown_conv_lists_valid_names():
    with pytest.raises(ValueError, match="valid convs: gat, gcn"):
        GATReasoner(conv="transformer")
