"""The route verifier: evidence maps, route sequences, the fit, saving, and the ``gat_verified`` planner."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from planning_graphs import E_LAD_D, E_LCX_P, E_LM, crossing_graph
from test_planners import SRC, TGT, TRUE_EDGES, crossing_scores

from angionav.planning import PlanningError, plan_route
from angionav.planning.planners import plan_routes
from angionav.planning.ranking import ROUTE_FEATURES, route_features
from angionav.planning.route_evidence import SEQUENCE_CHANNELS, evidence_maps, junction_positions, route_sequence
from angionav.planning.verifier import RouteVerifier, fit_verifier

CH = {name: i for i, name in enumerate(SEQUENCE_CHANNELS)}


def _tube_image(shape=(64, 96), row=32, radius=3.0, mu=0.05):
    """Beer-Lambert image of a horizontal tube (chord 2 sqrt(r^2 - d^2)) on a uniform background, and its mask."""
    rows = np.arange(shape[0])[:, None] - row
    chord = 2 * np.sqrt(np.clip(radius**2 - rows**2, 0, None)) * np.ones(shape)
    return 0.8 * np.exp(-mu * chord), chord > 0


def test_evidence_maps_measure_the_chord_and_the_radius():
    image, mask = _tube_image()
    maps = evidence_maps(image, mask)
    np.testing.assert_allclose(maps.attenuation[32, 10:-10], 0.05 * 6.0, atol=1e-6)  # mu x the chord 2r at the centre
    np.testing.assert_allclose(maps.attenuation[5, 10:-10], 0.0, atol=1e-6)  # the background is removed
    assert maps.radius[32, 40] == pytest.approx(3.0)
    assert maps.density[32, 40] == pytest.approx(5 / 9)  # 5 mask rows of the 9 x 9 window
    with pytest.raises(ValueError, match="one shape"):
        evidence_maps(image, mask[:10])


@pytest.mark.parametrize("shape", [(512, 512), (61, 203), (20, 9)])
def test_evidence_maps_equal_their_definition_in_scipy(shape):
    """The OpenCV filters give the maps the module docstring defines (scipy.ndimage's Gaussian, truncated at 4
    sigma, and uniform filter, both with 'reflect' borders, and its exact Euclidean distance transform), also on
    crops smaller than the Gaussian's kernel."""
    from scipy import ndimage

    rng = np.random.default_rng(0)
    mask = ndimage.binary_opening(rng.random(shape) < 0.6, iterations=1)
    image = np.clip(0.8 - 0.3 * mask + 0.05 * rng.standard_normal(shape), 0.0, 1.0)
    maps = evidence_maps(image, mask)
    att = -np.log(np.clip(image, 1e-3, None))
    off = (~mask).astype(np.float64)
    background = ndimage.gaussian_filter(att * off, 8.0) / np.maximum(ndimage.gaussian_filter(off, 8.0), 1e-3)
    np.testing.assert_allclose(maps.attenuation, att - background, atol=1e-5)
    np.testing.assert_allclose(maps.radius, ndimage.distance_transform_edt(mask), atol=1e-5)
    np.testing.assert_allclose(maps.density, ndimage.uniform_filter(mask.astype(np.float64), 9), atol=1e-12)


def test_route_sequence_of_a_straight_route_and_of_a_kink():
    image, mask = _tube_image()
    maps = evidence_maps(image, mask)
    straight = np.stack([np.full(60, 32), np.arange(10, 70)], 1)
    seq = route_sequence(straight, np.zeros((0, 2)), maps, straight[0], straight[-1])
    assert seq.shape == (len(SEQUENCE_CHANNELS), 30) and seq.dtype == np.float32
    np.testing.assert_allclose(seq[CH["turn_3"]], 0.0, atol=1e-6)
    np.testing.assert_allclose(seq[CH["radius"]], 3.0 / 5.0, atol=1e-6)
    np.testing.assert_allclose(seq[CH["attenuation_across_+8"]], 0.0, atol=1e-6)  # 8 px off a 3 px tube
    assert seq[CH["progress"]][0] == 0.0 and seq[CH["progress"]][-1] == 1.0
    assert seq[CH["from_source"]][0] == 0.0 and seq[CH["to_target"]][-1] <= 2 / 256  # sampled every 2 px
    assert not seq[CH["junction"]].any() and not seq[CH["shared"]].any()  # no other candidate given
    kink = np.concatenate([straight[:30], np.stack([np.arange(32, 62), np.full(30, 39)], 1)])  # a right angle
    seq = route_sequence(kink, np.array([[32.0, 39.0]]), maps, kink[0], kink[-1])
    assert seq[CH["turn_3"]].max() == pytest.approx(1.0, abs=0.05)  # 1 - cos 90 degrees at the corner
    assert seq[CH["junction"]].max() == pytest.approx(1.0)


def test_shared_channel_marks_where_other_candidates_run_along():
    image, mask = _tube_image()
    maps = evidence_maps(image, mask)
    route = np.stack([np.full(60, 32), np.arange(10, 70)], 1)
    same = route.copy()
    parallel = route + [1, 0]  # one row over: within the 1.5 px radius
    apart = np.concatenate([route[:30], route[30:] + [6, 0]])  # leaves the route half-way
    seq = route_sequence(route, np.zeros((0, 2)), maps, route[0], route[-1], [same, parallel, apart])
    shared = seq[CH["shared"]]
    np.testing.assert_allclose(shared[:14], 1.0)  # all three run along the first half
    np.testing.assert_allclose(shared[16:], 2 / 3)  # the third left it


def _toy_queries(n=80, seed=0):
    """Queries of 4 candidates whose correct one has no attenuation step; the wrong ones step up half-way."""
    rng = np.random.default_rng(seed)
    seqs, feats, labels = [], [], []
    for _ in range(n):
        good = int(rng.integers(4))
        qs = []
        for i in range(4):
            s = rng.normal(0, 0.05, size=(len(SEQUENCE_CHANNELS), int(rng.integers(20, 40)))).astype(np.float32)
            if i != good:
                s[CH["attenuation"], s.shape[1] // 2 :] += 1.0
            qs.append(s)
        seqs.append(qs)
        feats.append(rng.normal(size=(4, len(ROUTE_FEATURES))))
        labels.append([i == good for i in range(4)])
    return seqs, feats, labels


def test_fit_verifier_learns_an_evidence_pattern_and_saves(tmp_path):
    seqs, feats, labels = _toy_queries(160)
    verifier = fit_verifier(seqs, feats, labels, k=4, epochs=30, hidden=8)
    test_seqs, test_feats, test_labels = _toy_queries(40, seed=1)
    right = sum(
        y[int(np.argmax(verifier.score_sequences(s, f)))] for s, f, y in zip(test_seqs, test_feats, test_labels)
    )
    assert right >= 36  # chance: 10 of 40
    verifier.save(tmp_path / "v.pt")
    again = RouteVerifier.load(tmp_path / "v.pt")
    np.testing.assert_allclose(
        again.score_sequences(test_seqs[0], test_feats[0]), verifier.score_sequences(test_seqs[0], test_feats[0])
    )
    assert again.k == 4 and again.meta["queries"] == 160
    pair = fit_verifier(seqs, feats, labels, k=4, epochs=2, hidden=8, ensemble=2)
    assert len(pair.nets) == 2 and pair.meta["ensemble"] == 2
    each = [RouteVerifier(**{**vars(pair), "nets": [n]}).score_sequences(seqs[0], feats[0]) for n in pair.nets]
    np.testing.assert_allclose(pair.score_sequences(seqs[0], feats[0]), np.mean(each, axis=0), rtol=1e-5, atol=1e-6)
    pair.save(tmp_path / "pair.pt")
    assert len(RouteVerifier.load(tmp_path / "pair.pt").nets) == 2
    with pytest.raises(ValueError, match="nothing to fit"):
        fit_verifier([seqs[0]], [feats[0]], [[True] * 4], k=4)
    with pytest.raises(ValueError, match="features"):
        verifier.score_sequences(test_seqs[0], test_feats[0][:, :3])


def _plain_scores(verifier, seqs, feats):
    """Each sequence through the network on its own, with the convolutions' zero padding (no packing, no keep)."""
    import torch

    net = verifier.nets[0]
    out = []
    with torch.no_grad():
        for s, f in zip(seqs, feats):
            x = torch.as_tensor((s - verifier.seq_mean[:, None]) / verifier.seq_std[:, None], dtype=torch.float32)
            z = net.conv(x[None])
            ff = torch.as_tensor((f[None] - verifier.feat_mean) / verifier.feat_std, dtype=torch.float32)
            out.append(float(net.head(torch.cat([z.max(2).values, z.mean(2)], 1))[0, 0] + net.linear(ff)[0, 0]))
    return np.array(out)


def test_a_candidates_score_does_not_depend_on_the_candidates_batched_with_it(monkeypatch):
    import angionav.planning.verifier as verifier_module

    seqs, feats, labels = _toy_queries(40)
    verifier = fit_verifier(seqs, feats, labels, k=4, epochs=2, hidden=8)
    rng = np.random.default_rng(3)
    batch = [rng.normal(size=(len(SEQUENCE_CHANNELS), n)) for n in (5, 300, 37, 1, 90)]  # very unequal lengths
    f = rng.normal(size=(len(batch), len(ROUTE_FEATURES)))
    together = verifier.score_sequences(batch, f)
    alone = np.array([verifier.score_sequences([s], f[i : i + 1])[0] for i, s in enumerate(batch)])
    np.testing.assert_allclose(together, alone, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(together, _plain_scores(verifier, batch, f), rtol=1e-5, atol=1e-5)
    monkeypatch.setattr(verifier_module, "_PACK_ROW", 64)  # several rows, one wider than the row for the 300
    np.testing.assert_allclose(verifier.score_sequences(batch, f), together, rtol=1e-5, atol=1e-5)


def test_a_verifier_of_the_older_padded_layout_is_refused(tmp_path):
    import torch

    seqs, feats, labels = _toy_queries(20)
    fit_verifier(seqs, feats, labels, k=4, epochs=1, hidden=8).save(tmp_path / "v.pt")
    doc = torch.load(tmp_path / "v.pt", weights_only=True)
    del doc["layout"]
    torch.save(doc, tmp_path / "old.pt")
    with pytest.raises(ValueError, match="older verifier .*refit"):
        RouteVerifier.load(tmp_path / "old.pt")


class _PickLongest(RouteVerifier):
    """A verifier that prefers the candidate with the most junctions near it (a stand-in with a known choice)."""

    def __init__(self, k=4):
        self.k = k

    def score_sequences(self, seqs, feats):
        return np.array([s[CH["junction"]].sum() for s in seqs])


def test_gat_verified_returns_the_verifiers_choice():
    graph, scores = crossing_graph(), crossing_scores()
    image = np.where(graph.mask, 0.5, 0.9)
    cands = plan_routes(graph, SRC, TGT, planner="gat_transitions", scores=scores, k=4)
    pick = _PickLongest()
    want = int(np.argmax(pick.score(cands, graph, scores, image, SRC, TGT)))
    route = plan_route(graph, SRC, TGT, planner="gat_verified", scores=scores, verifier=pick, image=image)
    assert route.edges == cands[want].edges and route.planner == "gat_verified"
    routes = plan_routes(graph, SRC, TGT, planner="gat_verified", scores=scores, verifier=pick, image=image, k=4)
    assert len(routes) == len(cands) == 2 and routes[0].edges == cands[want].edges  # the graph has two routes
    assert {tuple(r.edges) for r in routes} <= {tuple(c.edges) for c in cands}
    # each route carries the chooser's softmax probability over the candidates; the chosen one has the largest
    s = pick.score(cands, graph, scores, image, SRC, TGT)
    p = np.exp(s - s.max()) / np.exp(s - s.max()).sum()
    assert route.choice_probability == pytest.approx(p[want])
    assert sum(r.choice_probability for r in routes) == pytest.approx(1.0)
    assert routes[0].choice_probability == max(r.choice_probability for r in routes)
    assert cands[0].choice_probability is None  # gat_transitions has no chooser
    for missing in ({"verifier": None, "image": image}, {"verifier": pick, "image": None}):
        with pytest.raises(PlanningError, match="gat_verified"):
            plan_route(graph, SRC, TGT, planner="gat_verified", scores=scores, **missing)


def test_a_fitted_verifier_chooses_the_straight_route_through_the_crossing():
    """Fit on the crossing graph: the route that switches vessel at X is wrong; the verifier learns it."""
    graph, scores = crossing_graph(), crossing_scores()
    image = np.where(graph.mask, 0.5, 0.9)
    cands = plan_routes(graph, SRC, TGT, planner="gat_transitions", scores=scores, k=4)
    from angionav.planning.route_evidence import candidate_sequences

    seqs = candidate_sequences(cands, graph, image, SRC, TGT)
    feats = route_features(cands, graph, scores, scores.transition_geometry)
    ok = [r.edges == TRUE_EDGES for r in cands]
    assert any(ok) and not all(ok) and [E_LM, E_LCX_P, E_LAD_D] in [r.edges for r in cands]
    verifier = fit_verifier([seqs] * 8, [feats] * 8, [ok] * 8, k=4, epochs=100, hidden=8)
    route = plan_route(graph, SRC, TGT, planner="gat_verified", scores=scores, verifier=verifier, image=image)
    assert route.edges == TRUE_EDGES
    assert junction_positions(graph).shape == (2, 2)  # the bifurcation and the crossing


def test_reasoner_loads_the_route_verifier_beside_its_weights(tmp_path):
    from angionav.errors import RunError
    from angionav.reasoning.loading import VERIFIER_FILE, Reasoner

    folder = tmp_path / "gat"
    shutil.copytree(Path(__file__).resolve().parents[1] / "models" / "phantom_gat", folder)
    (folder / VERIFIER_FILE).unlink(missing_ok=True)
    assert Reasoner.from_run(folder).verifier is None
    seqs, feats, labels = _toy_queries(8)
    fit_verifier(seqs, feats, labels, k=3, epochs=1, hidden=4).save(folder / VERIFIER_FILE)
    assert Reasoner.from_run(folder).verifier.k == 3
    (folder / VERIFIER_FILE).write_bytes(b"not a torch file")
    with pytest.raises(RunError, match=VERIFIER_FILE):
        Reasoner.from_run(folder)
    assert Reasoner.from_run(folder, choosers=False).verifier is None  # fitting a new one does not read it


def test_pipeline_and_table3_refuse_gat_verified_without_a_verifier():
    from angionav.errors import ConfigError
    from angionav.evaluation.table3 import PlanningRequestError, Variant, run_cases
    from angionav.pipeline import Pipeline
    from angionav.reasoning.gat import GATReasoner
    from angionav.reasoning.loading import Reasoner

    bare = Reasoner(net=GATReasoner().eval())
    with pytest.raises(ConfigError, match="route_verifier.pt"):
        Pipeline(None, {}, bare, planner="gat_verified")
    with pytest.raises(PlanningRequestError, match="route_verifier.pt"):
        run_cases([], Variant("", ["gat_verified"], True, None, None, bare))


def test_ranking_data_fits_a_verifier_on_phantom_seeds(tmp_path, capsys):
    from angionav.evaluation.ranking_data import main

    out = tmp_path / "route_verifier.pt"
    rc = main(
        ["models/phantom_gat", "phantom-seeds:52000:6", "--k", "4", "--verifier", "--epochs", "2", "--out", str(out)]
        + ["--holdout", "phantom-seeds:53000:2"]
    )
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "fitted:" in text and "held out:" in text
    verifier = RouteVerifier.load(out)
    assert verifier.k == 4 and verifier.meta["case_sets"] == ["phantom-seeds:52000:6"]
    assert verifier.meta["holdout_cases"] >= 1


def test_ranking_data_fits_on_graphs_of_ground_truth_and_predicted_masks(tmp_path, capsys):
    from angionav.evaluation.ranking_data import main

    out = tmp_path / "route_verifier.pt"
    args = ["models/phantom_gat", "phantom-seeds:52000:4", "--k", "4", "--verifier", "--epochs", "1", "--out", str(out)]
    assert main([*args, "--masks", "predicted"]) == 1
    assert "error: --masks predicted needs --segmentation-run" in capsys.readouterr().out
    rc = main(
        [*args, "--masks", "ground_truth", "predicted", "--segmentation-run", "models/phantom_scarunet512"]
        + ["--holdout", "phantom-seeds:53000:2"]
    )
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "held out, ground_truth:" in text and "held out, predicted:" in text
    meta = RouteVerifier.load(out).meta
    assert meta["masks"] == ["ground_truth", "predicted"]
    assert meta["segmentation_run"] == "models/phantom_scarunet512"
    assert meta["holdout_cases"] == meta["holdout_ground_truth_cases"] + meta["holdout_predicted_cases"]
    # more case sets on ground-truth graphs only: their cases are added once, without segmenting them
    rc = main([*args, "--ground-truth-case-sets", "phantom-seeds:52004:4"])
    assert rc == 0, capsys.readouterr().out
    more = RouteVerifier.load(out).meta
    assert more["ground_truth_case_sets"] == ["phantom-seeds:52004:4"] and more["masks"] == ["ground_truth"]
    alone = main([*args, "--out", str(tmp_path / "alone.pt")])
    assert alone == 0 and more["fit_cases"] > RouteVerifier.load(tmp_path / "alone.pt").meta["fit_cases"]


def test_candidate_sequences_on_a_crop_equal_those_on_the_whole_image():
    """The crop round the candidates gives the same sequences as evidence maps of the whole phantom image."""
    from angionav.graph import build_vessel_graph
    from angionav.planning.cases import read_cases
    from angionav.planning.phantom_truth import phantom_arrays
    from angionav.planning.route_evidence import candidate_sequences

    case = read_cases(Path(__file__).resolve().parents[1] / "experiments" / "cases" / "phantom_crossings_test.jsonl")[0]
    image, mask, _, _ = phantom_arrays(int(case.image.split(":")[1]))
    graph = build_vessel_graph(mask, (1.0, 1.0))
    routes = plan_routes(graph, case.source_rc, case.target_rc, planner="dijkstra", snap_tolerance_px=30)
    routes += plan_routes(graph, case.source_rc, case.target_rc, planner="heuristic", k=3, snap_tolerance_px=30)
    cropped = candidate_sequences(routes, graph, image, case.source_rc, case.target_rc, cache=False)
    cached = candidate_sequences(routes, graph, image, case.source_rc, case.target_rc)  # the whole image's maps
    for a, b in zip(cropped, cached):
        np.testing.assert_allclose(a, b, atol=1e-5)
    maps = evidence_maps(image, graph.mask)
    junctions = junction_positions(graph)
    paths = [r.pixel_path for r in routes]
    for i, (r, got) in enumerate(zip(routes, cropped)):
        others = paths[:i] + paths[i + 1 :]
        want = route_sequence(r.pixel_path, junctions, maps, case.source_rc, case.target_rc, others)
        np.testing.assert_allclose(got, want, atol=1e-5)


def test_image_evidence_is_computed_once_per_graph_and_image():
    import gc

    from planning_graphs import make_graph

    from angionav.planning import route_evidence as V

    image, mask = _tube_image()
    graph = make_graph([(32, 4), (32, 90)], [(0, 1, [])], shape=mask.shape)
    first = V.image_evidence(graph, image)
    assert V.image_evidence(graph, image.copy()) is first  # same bytes: the maps are reused
    other = V.image_evidence(graph, image * 0.5)  # another image: computed anew
    assert other is not first
    np.testing.assert_allclose(other.radius, first.radius)
    key = id(graph)
    del graph
    gc.collect()
    assert key not in V._MAPS  # gone with its graph


def test_fit_temperature_recovers_the_temperature_that_made_the_outcomes():
    """Queries whose chosen candidate is right with probability softmax(s / 4).max(): the fit finds T near 4, and
    the choice probabilities it gives match the hit rate; the choice is the same at any temperature."""
    from angionav.planning.verifier import choice_probabilities, fit_temperature

    rng = np.random.default_rng(0)
    scores = [rng.normal(0.0, 8.0, size=10) for _ in range(3000)]
    truth = [choice_probabilities(s, 4.0).max() for s in scores]
    right = rng.random(len(scores)) < np.array(truth)
    t = fit_temperature(scores, right)
    assert t == pytest.approx(4.0, rel=0.15)
    p = np.array([choice_probabilities(s, t).max() for s in scores])
    assert p.mean() == pytest.approx(right.mean(), abs=0.03)
    assert all(np.argmax(choice_probabilities(s, t)) == np.argmax(s) for s in scores[:50])
    assert choice_probabilities(np.array([1.0, 1.0])).tolist() == [0.5, 0.5]
    with pytest.raises(ValueError, match="outcomes"):
        fit_temperature(scores[:3], right[:2])


def test_reasoner_reads_the_verifiers_temperature_beside_it(tmp_path):
    import json

    from angionav.errors import RunError
    from angionav.reasoning.loading import CALIBRATION_FILE, VERIFIER_FILE, Reasoner

    folder = tmp_path / "gat"
    shutil.copytree(Path(__file__).resolve().parents[1] / "models" / "phantom_gat", folder)
    (folder / CALIBRATION_FILE).unlink(missing_ok=True)
    seqs, feats, labels = _toy_queries(8)
    fit_verifier(seqs, feats, labels, k=3, epochs=1, hidden=4).save(folder / VERIFIER_FILE)
    assert Reasoner.from_run(folder).verifier.temperature == 1.0  # no calibration: the fitted softmax
    (folder / CALIBRATION_FILE).write_text(json.dumps({"temperature": 6.5}))
    assert Reasoner.from_run(folder).verifier.temperature == 6.5
    for bad in ("{}", '{"temperature": -1}', "not json"):
        (folder / CALIBRATION_FILE).write_text(bad)
        with pytest.raises(RunError, match=CALIBRATION_FILE):
            Reasoner.from_run(folder)


def test_a_temperature_changes_the_probability_not_the_choice():
    graph, scores = crossing_graph(), crossing_scores()
    image = np.where(graph.mask, 0.5, 0.9)
    pick = _PickLongest()
    sharp = plan_routes(graph, SRC, TGT, planner="gat_verified", scores=scores, verifier=pick, image=image, k=4)
    pick.temperature = 50.0
    soft = plan_routes(graph, SRC, TGT, planner="gat_verified", scores=scores, verifier=pick, image=image, k=4)
    assert [r.edges for r in soft] == [r.edges for r in sharp]
    assert 0.5 <= soft[0].choice_probability < sharp[0].choice_probability


def test_ranking_data_calibrates_the_shipped_verifier(tmp_path, capsys):
    import json

    from angionav.evaluation.ranking_data import main

    out = tmp_path / "route_verifier_calibration.json"
    rc = main(["models/phantom_gat", "phantom-seeds:53000:3", "--calibrate", "--holdout", "phantom-seeds:53003:2"]
              + ["--out", str(out)])  # fmt: skip
    text = capsys.readouterr().out
    assert rc == 0, text
    doc = json.loads(out.read_text())
    assert doc["temperature"] > 0 and "temperature" in text
    fit = doc["fit"]["all_calibrated"]
    assert fit["routes"] >= 1 and sum(b["routes"] for b in fit["bins"]) == fit["routes"]
    assert doc["holdout"]["ground_truth_uncalibrated"]["routes"] >= 1
    assert main(["models/phantom_gat", "phantom-seeds:53000:1", "--calibrate", "--masks", "predicted"]
                + ["--out", str(out)]) == 1  # fmt: skip
    assert "--segmentation-run" in capsys.readouterr().out


def test_plan_settings_name_the_verifiers_temperature():
    import json

    from angionav.pipeline import Pipeline
    from angionav.reasoning.loading import CALIBRATION_FILE, Reasoner

    folder = Path(__file__).resolve().parents[1] / "models" / "phantom_gat"
    reasoner = Reasoner.from_run(folder)
    want = json.loads((folder / CALIBRATION_FILE).read_text())["temperature"]
    settings = Pipeline(None, {}, reasoner, planner="gat_verified").settings(mask_given=True)
    assert settings["verifier_temperature"] == pytest.approx(want)
    assert "verifier_temperature" not in Pipeline(None, {}, reasoner, planner="gat_ranked").settings(True)
