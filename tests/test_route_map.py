"""Route maps (angionav.reasoning.route_map, route_training) and the route_map planner."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from angionav.data.phantom.generate import generate_phantom
from angionav.evaluation import route_metrics
from angionav.planning import GraphScores, PlanningError, plan_route
from angionav.reasoning import route_map as rm
from angionav.reasoning.route_training import route_loss
from angionav.symmetry import dihedral


def test_cover_margin_is_the_metric_s():
    assert rm.COVER_MARGIN_PX == route_metrics.COVER_MARGIN_PX


def test_route_cover_equals_the_metric_s_cover():
    """The training target is exactly the band topological success accepts (truth_from_phantom's radius)."""
    s = generate_phantom(7)
    rr, cc = np.nonzero(s.mask)
    for route in s.routes:
        cover = rm.route_cover(s, route)
        truth = route_metrics.truth_from_phantom(s, route)
        d, j = truth.tree.query(np.stack([rr, cc], 1).astype(float))
        ref = np.zeros(s.mask.shape, np.float32)
        ref[rr, cc] = d <= truth.radius_px[j] + route_metrics.COVER_MARGIN_PX
        np.testing.assert_array_equal(cover, ref)
        assert not cover[~s.mask].any()
        end = np.round(route.path_rc[-1]).astype(int)
        assert cover[end[0], end[1]] == 1.0


def test_route_inputs_channels():
    mask = np.zeros((64, 64), bool)
    mask[30:34, 4:60] = True  # a horizontal vessel
    image = np.where(mask, 0.2, 0.8).astype(np.float32)
    x = rm.route_inputs(image, mask, (32, 5), (32, 58), size=64)
    assert x.shape == (4, 64, 64) and x.dtype == np.float32
    assert x.min() >= 0 and x.max() <= 1
    np.testing.assert_allclose(x * 255, np.round(x * 255), atol=1e-4)  # quantised as the cache stores it
    np.testing.assert_allclose(x[0], np.round(image * 255) / 255, atol=1e-6)
    src, tgt = x[2, 32], x[3, 32]
    assert src[5] == 0 and tgt[58] == 0
    assert np.all(np.diff(src[5:59]) >= 0) and np.all(np.diff(tgt[5:59]) <= 0)  # grows away from each point
    # Off the mask a pixel costs OUTSIDE_COST: two rows above the vessel cost about 30 px, not 4.
    assert x[2, 28, 20] - x[2, 32, 20] > 25 / 64 / rm.DISTANCE_CLIP
    with pytest.raises(ValueError):
        rm.route_inputs(image, mask[:10], (0, 0), (1, 1))


def test_geodesic_distance_follows_the_mask():
    mask = np.zeros((40, 40), bool)
    mask[5:8, 5:35] = True
    mask[5:35, 32:35] = True  # an L-shaped vessel
    d = rm.geodesic_distance(mask, (6, 6))
    assert d[6, 6] == 0
    assert 50 < d[33, 33] < 60  # along the L (about 27 + 27 px), not the 38 px diagonal through the background


def test_dihedral_gives_eight_symmetries():
    x = torch.arange(9.0).reshape(1, 1, 3, 3)
    seen = {tuple(dihedral(x, k, f).flatten().tolist()) for k in range(4) for f in (False, True)}
    assert len(seen) == 8


def test_route_loss_prefers_the_truth():
    y = torch.zeros(1, 1, 8, 8)
    y[..., 2:4, :] = 1.0
    mask = torch.zeros_like(y)
    mask[..., 1:5, :] = 1.0
    good = route_loss(torch.where(y > 0, 6.0, -6.0), y, mask)
    bad = route_loss(torch.where(y > 0, -6.0, 6.0), y, mask)
    assert good["loss"] < 0.05 < bad["loss"]
    # Outside the mask the answer is known: it costs nothing there.
    outside = torch.where(mask > 0, torch.where(y > 0, 6.0, -6.0), 6.0)
    assert route_loss(outside, y, mask)["bce"] == pytest.approx(float(good["bce"]))
    # A pixel weight moves the BCE towards the weighted pixels' own loss.
    wrong_row = torch.where(y > 0, 6.0, -6.0)
    wrong_row[..., 1, :] = 6.0  # row 1 (in the mask, off the route) called on-route
    weight = torch.ones_like(y)
    weight[..., 1, :] = 5.0
    plain, weighted = route_loss(wrong_row, y, mask)["bce"], route_loss(wrong_row, y, mask, pixel_weight=weight)["bce"]
    assert weighted > plain


def _crossing_scores(graph, prefer_edges: set[int]) -> GraphScores:
    prob = np.zeros(graph.shape, np.float32)
    for e in prefer_edges:
        p = graph.edge_paths[e]
        prob[p[:, 0], p[:, 1]] = 1.0
    return GraphScores(np.ones(graph.num_edges), pixel_cost=rm.route_pixel_costs(graph.edge_paths, prob))


def test_route_map_planner_follows_the_map_through_a_crossing():
    """Two routes reach the LAD's end through the X crossing (straight on along the LAD, or the shorter LCX and a
    switch at X); the planner takes the one the map marks, whatever their lengths."""
    from planning_graphs import CROSS, E_LAD_D, E_LAD_P, E_LCX_P, E_LM, LAD_END, OSTIUM, crossing_graph

    graph = crossing_graph()
    src, tgt = tuple(graph.node_rc[OSTIUM]), tuple(graph.node_rc[LAD_END])
    for prefer in ([E_LM, E_LAD_P, E_LAD_D], [E_LM, E_LCX_P, E_LAD_D]):
        route = plan_route(graph, src, tgt, planner="route_map", scores=_crossing_scores(graph, set(prefer)))
        assert route.planner == "route_map"
        assert route.edges == prefer and CROSS in route.nodes


def test_route_map_planner_needs_pixel_costs():
    from planning_graphs import LAD_END, OSTIUM, crossing_graph

    graph = crossing_graph()
    src, tgt = tuple(graph.node_rc[OSTIUM]), tuple(graph.node_rc[LAD_END])
    with pytest.raises(PlanningError, match="route_run"):
        plan_route(graph, src, tgt, planner="route_map", scores=None)
    with pytest.raises(ValueError, match="k > 1"):
        from angionav.planning import plan_routes

        plan_routes(graph, src, tgt, planner="route_map", scores=_crossing_scores(graph, set()), k=2)


def test_pipeline_refuses_route_map_without_a_model():
    from angionav.errors import ConfigError
    from angionav.pipeline import Pipeline

    with pytest.raises(ConfigError, match="route_run"):
        Pipeline(None, None, None, planner="route_map")


def _train_cfg(tmp_path, overrides):
    from conftest import REPO
    from hydra import compose, initialize_config_dir

    import angionav.config  # noqa: F401

    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        return compose(
            "train",
            overrides=[
                "task=route_map",
                "data.num_samples.train=1",
                "data.num_samples.val=1",
                "data.size=64",
                "data.batch_size=2",
                "model.base_width=4",
                "model.depth=2",
                "trainer.enable_progress_bar=false",
                "num_threads=1",
                f"run_dir={tmp_path}",
                f"data.cache_root={tmp_path / 'cache'}",
                *overrides,
            ],
        )


def test_task_route_map_trains_and_its_model_plans(tmp_path):
    """train.py task=route_map composes and fits (fast_dev_run); the exported model plans a phantom case."""
    from angionav.pipeline import Pipeline
    from angionav.runs import export_run
    from angionav.train import run

    cfg = _train_cfg(tmp_path / "run", ["trainer.fast_dev_run=true"])
    assert cfg.module._target_ == "angionav.reasoning.route_training.RouteMapModule"
    assert cfg.monitor == "val/route_dice" and cfg.model.in_channels == 4
    metrics = run(cfg)
    assert np.isfinite(metrics["val/loss"]) and 0.0 <= metrics["val/route_dice"] <= 1.0
    assert list((tmp_path / "run" / "cache" / "route_map").glob("*/0.npz"))  # cached per seed
    out = export_run(tmp_path / "run", tmp_path / "model", checkpoint="last")
    mapper = rm.RouteMapper.from_run(out)
    assert mapper.size == 64
    s = generate_phantom(100000)
    route = s.routes[0]
    prob = mapper.prob(s.image, s.mask, route.path_rc[0], route.path_rc[-1])
    assert prob.shape == s.image.shape and 0.0 <= prob.min() <= prob.max() <= 1.0
    result = Pipeline(None, None, None, planner="route_map", route_mapper=mapper).plan(
        s.image, route.path_rc[0][::-1], route.path_rc[-1][::-1], mask=s.mask
    )
    assert result.route.planner == "route_map" and len(result.route_pixels_rc) > 10


def test_tta_equals_the_plain_map_for_an_equivariant_network():
    """The eight symmetries are undone correctly: a 1x1 convolution commutes with all of them."""
    torch.manual_seed(0)
    net = torch.nn.Conv2d(4, 1, 1)
    s = generate_phantom(100000)
    ends = s.routes[0].path_rc[0], s.routes[0].path_rc[-1]
    plain = rm.RouteMapper(net, 64).prob(s.image, s.mask, *ends)
    tta = rm.RouteMapper(net, 64, tta=True).prob(s.image, s.mask, *ends)
    np.testing.assert_allclose(tta, plain, atol=1e-6)


def test_disputed_pixels_are_the_shortcut_and_the_detour():
    """A ring of vessel: the true route goes round the long side. The short side is the shortcut, the far part
    of the long side the detour; the shared ends and the background are not disputed."""
    from angionav.reasoning.route_training import disputed_pixels

    mask = np.zeros((64, 64), bool)
    mask[10:13, 10:54] = True  # short side (top)
    mask[10:54, 10:13] = mask[51:54, 10:54] = mask[10:54, 51:54] = True  # the long way round
    src, tgt = (11, 11), (11, 52)
    cover = np.zeros_like(mask)
    cover[10:54, 10:13] = cover[51:54, 10:54] = cover[10:54, 51:54] = True
    x = torch.from_numpy(rm.route_inputs(np.where(mask, 0.2, 0.8), mask, src, tgt, size=64))[None]
    y = torch.from_numpy(cover.astype(np.float32))[None, None]
    d = disputed_pixels(x, y)[0, 0].numpy()
    assert d[11, 30] and d[52, 30]  # the middle of the short side (shortcut) and of the bottom (detour)
    assert not d[11, 11] and not d[40, 30] and not d[~mask].any()
