"""The user's pipeline end to end: phantom and real images, given masks and trained models, JSON agreement."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from omegaconf import OmegaConf
from scipy import ndimage

from angionav.outputs import PipelineResult, route_decisions, write_outputs
from angionav.pipeline import Pipeline
from angionav.segmentation.inference import Segmenter

ARCADE_HELP = "real ARCADE data not found (../shared/data/arcade from the repo root)"


def cross_image(size: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """(image, mask): a horizontal vessel, a branch up-right and a vessel crossing both, on (size, size)."""
    s = size / 64
    m = np.zeros((size, size), np.uint8)
    cv2.line(m, (int(5 * s), int(32 * s)), (int(58 * s), int(32 * s)), 1, max(3, int(3 * s)))
    cv2.line(m, (int(32 * s), int(32 * s)), (int(50 * s), int(5 * s)), 1, max(3, int(3 * s)))
    cv2.line(m, (int(12 * s), int(5 * s)), (int(40 * s), int(60 * s)), 1, max(3, int(3 * s)))
    return np.where(m > 0, 0.25, 0.8).astype(np.float32), m.astype(bool)


def write_run(root: Path, model: dict, state: dict, image_size: int | None = 64, threshold: float = 0.5) -> Path:
    """A run directory as train.py leaves it: config.yaml (model/module/data) and checkpoints/best.ckpt."""
    root.mkdir(parents=True, exist_ok=True)
    OmegaConf.save(
        OmegaConf.create({"model": model, "module": {"threshold": threshold}, "data": {"image_size": image_size}}),
        root / "config.yaml",
    )
    (root / "checkpoints").mkdir(exist_ok=True)
    torch.save(
        {"state_dict": {f"net.{k}": v for k, v in state.items()}, "epoch": 0}, root / "checkpoints" / "best.ckpt"
    )
    return root


def darkness_run(root: Path, image_size: int | None = 64) -> Path:
    """A 'trained' 1x1-conv segmenter with known output: logit = 20 - 40 x, so vessel iff intensity < 0.5."""
    model = {"_target_": "torch.nn.Conv2d", "in_channels": 1, "out_channels": 1, "kernel_size": 1}
    return write_run(root, model, {"weight": torch.full((1, 1, 1, 1), -40.0), "bias": torch.tensor([20.0])}, image_size)


def tiny_scarunet_run(root: Path, **overrides) -> Path:
    """An untrained SCAR-UNet (base width 4, depth 2) saved as a run."""
    from angionav.segmentation.scarunet import SCARUNet

    model = {"_target_": "angionav.segmentation.scarunet.SCARUNet", "base_width": 4, "depth": 2, "aux": True}
    torch.manual_seed(0)
    net = SCARUNet(**{k: v for k, v in model.items() if k != "_target_"})
    return write_run(root, model, net.state_dict(), **overrides)


def check_route(result: PipelineResult, json_path: Path, source_xy, target_xy, vessel: np.ndarray) -> None:
    """The route stays in the vessel, joins the two points, and the JSON says the same."""
    inside = ndimage.binary_dilation(vessel, iterations=1)
    px = result.route_pixels_rc
    assert len(px) > 5 and inside[px[:, 0], px[:, 1]].all()
    smooth = np.round(result.route_rc).astype(int)
    assert inside[smooth[:, 0], smooth[:, 1]].mean() > 0.97
    step = np.abs(np.diff(px, axis=0)).max(axis=1)
    assert step.max() <= 2  # a connected chain of pixels (<= 2 only where the model grid was resized)
    src, tgt = np.array(source_xy[::-1], float), np.array(target_xy[::-1], float)
    assert np.linalg.norm(result.route_rc[0] - src) < 6 and np.linalg.norm(result.route_rc[-1] - tgt) < 6
    record = json.loads(json_path.read_text())
    assert record["source_xy"] == pytest.approx(list(source_xy), abs=0.01)
    assert record["target_xy"] == pytest.approx(list(target_xy), abs=0.01)
    np.testing.assert_allclose(np.array(record["route_xy"])[:, ::-1], result.route_rc, atol=0.01)
    assert record["nodes"] == result.route.nodes and len(record["nodes_xy"]) == len(record["nodes"])
    assert len(record["crossings"]) == len(result.crossings)
    if result.resize.is_identity:  # the length can be recomputed from the JSON's own pixels and spacing
        pix = np.array(record["route_pixels_xy"], float)[:, ::-1]
        s = np.array(record["spacing_mm"] or [1.0, 1.0])
        assert record["length"] == pytest.approx(np.linalg.norm(np.diff(pix, axis=0) * s, axis=1).sum(), abs=1e-3)
    assert record["length_unit"] == ("mm" if record["spacing_mm"] else "px")
    assert set(record["timings_s"]) >= {"segmentation", "graph", "patches", "gat", "planning", "total"}


@pytest.mark.parametrize("planner", ["dijkstra", "heuristic"])
def test_phantom_route_with_given_mask(tmp_path: Path, planner: str) -> None:
    from angionav.data.phantom.generate import generate_phantom

    sample = generate_phantom(3, {"size": 128})
    route = max(sample.routes, key=lambda r: len(r.path_rc))
    src, tgt = route.path_rc[0][::-1].tolist(), route.path_rc[-1][::-1].tolist()
    pipe = Pipeline(None, {}, planner=planner)
    result = pipe.plan(sample.image, src, tgt, mask=sample.mask, spacing=sample.spacing)
    png, js = write_outputs(result, tmp_path, "phantom")
    check_route(result, js, src, tgt, result.graph.mask)
    assert (
        result.length_unit == "mm" and result.length > 0.5 * np.linalg.norm(np.subtract(src, tgt)) * sample.spacing[0]
    )
    assert cv2.imread(str(png)).shape[0] >= 512


def test_trained_model_path_segments_and_resizes(tmp_path: Path) -> None:
    image, mask = cross_image(100)
    seg = Segmenter.from_run(darkness_run(tmp_path / "seg", image_size=64))
    assert seg.input_size == 64 and seg.threshold == 0.5
    np.testing.assert_array_equal(seg.predict_mask(image), mask)
    img_file = tmp_path / "cross.png"
    cv2.imwrite(str(img_file), np.round(image * 255).astype(np.uint8))
    result = Pipeline(seg, {}, planner="dijkstra").plan(img_file, (9, 50), (77, 10))
    assert result.resize.model_shape == (64, 64) and result.image.shape == (100, 100)
    assert result.mask.shape == (100, 100) and (result.mask == mask).mean() > 0.97
    _, js = write_outputs(result, tmp_path)
    check_route(result, js, (9, 50), (77, 10), ndimage.binary_dilation(mask, iterations=1))
    # Lengths come out in the image's own pixels although the graph lives on the 64x64 grid:
    # (9, 50) -> the branching point (50, 50) -> (77, 10) along straight vessels.
    assert result.length == pytest.approx(41 + np.hypot(77 - 50, 50 - 10), rel=0.1)
    # The record names what made the route: a segmented mask, the segmenter's run and settings.
    record = json.loads(js.read_text())
    settings = record["settings"]
    assert settings["mask"] == "segmented" and settings["reasoning_run"] is None
    assert record["choice_probability"] is None  # dijkstra chooses among no candidates
    assert settings["segmentation"] == {
        "run_id": seg.run_id,
        "threshold": 0.5,
        "input_size": 64,
        "tile_size": None,
        "tta": "none",
        "runtime": "torch",
    }
    assert seg.run_id and settings["gaps"]["enabled"] is False and settings["graph"]["min_spur_length"] == 10.0
    given = Pipeline(seg, {}, planner="dijkstra").plan(img_file, (9, 50), (77, 10), mask=mask)
    assert given.to_json()["settings"]["mask"] == "given" and given.to_json()["settings"]["segmentation"] is None


def test_decisions_are_reported_and_flagged(tmp_path: Path) -> None:
    image, mask = cross_image(64)
    result = Pipeline(None, {}, planner="heuristic", uncertain_margin=0.2).plan(image, (6, 32), (49, 6), mask=mask)
    assert len(result.crossings) >= 1
    d = result.crossings[0]
    assert d.kind in ("crossing", "bifurcation") and d.decision.startswith(("branch left", "straight"))
    assert abs(d.rc[0] - 32) < 6 and abs(d.rc[1] - 32) < 6  # at the branching point (row 32, col 32)


def test_tiny_scarunet_checkpoint_loads_and_predicts(tmp_path: Path) -> None:
    seg = Segmenter.from_run(tiny_scarunet_run(tmp_path / "run") / "checkpoints" / "best.ckpt")
    assert seg.size_multiple == 4 and seg.input_size == 64
    probs = seg.predict_probs(np.random.default_rng(0).random((64, 64)).astype(np.float32))
    assert probs.shape == (64, 64) and probs.dtype == np.float32 and 0.0 < probs.min() <= probs.max() < 1.0


@pytest.mark.real_data
def test_arcade_image_route(tmp_path: Path, arcade_root: Path) -> None:
    from skimage.morphology import skeletonize

    from angionav.data.arcade import load_arcade_sample

    sample = load_arcade_sample(arcade_root, "val", "1")
    labels, n = ndimage.label(sample.mask, np.ones((3, 3)))
    largest = labels == (np.argmax(np.bincount(labels.ravel())[1:]) + 1)
    skel = np.argwhere(skeletonize(largest))
    a, b = skel[np.argmin(skel[:, 1])], skel[np.argmax(skel[:, 1])]
    src, tgt = (int(a[1]), int(a[0])), (int(b[1]), int(b[0]))
    mask_file = tmp_path / "mask.png"
    cv2.imwrite(str(mask_file), sample.mask.astype(np.uint8) * 255)
    image_file = arcade_root / "syntax" / "val" / "images" / "1.png"
    result = Pipeline(None, {}, planner="dijkstra").plan(image_file, src, tgt, mask=mask_file)
    _, js = write_outputs(result, tmp_path, "arcade1")
    assert result.image.shape == (512, 512)
    check_route(result, js, src, tgt, result.graph.mask)


def test_demo_dataset_generates_each_phantom_once_and_matches_the_phantom_dataset() -> None:
    from angionav.data.phantom import PhantomSegmentationDataset
    from angionav.demo import GeneratedOncePhantomDataset

    plain = PhantomSegmentationDataset(2, seed=7, config={"size": 64})
    once = GeneratedOncePhantomDataset(2, seed=7, config={"size": 64})
    for i in (0, 1, -1):
        a, b = plain[i], once[i]
        assert a["name"] == b["name"]
        torch.testing.assert_close(a["image"], b["image"])
        torch.testing.assert_close(a["mask"], b["mask"])
    kept = once._made[0][0]
    assert once[0] is not None and once._made[0][0] is kept  # served from memory, not generated again
    with pytest.raises(IndexError):
        once[2]


def test_demo_reuses_a_run_made_from_the_same_settings(tmp_path: Path) -> None:
    from angionav.demo import _stamp, ensure_run

    run = darkness_run(tmp_path / "segmentation")
    (run / "demo_stamp.txt").write_text(_stamp(["a=1"]))
    said = []
    assert ensure_run(run, ["a=1"], log=said.append) == run
    assert said == [f"reusing {run}"]


def test_decision_flags_follow_the_probability() -> None:
    from angionav.data.resize import Resize
    from angionav.planning import PlannedRoute

    path = np.array([[10, c] for c in range(0, 21)] + [[10 + k, 20 + k] for k in range(1, 15)])
    decisions = [
        dict(group=g, rc=(10.0, 20.0), edge_in=0, edge_out=1, probability=p, is_crossing_predicted=g == 1)
        for g, p in enumerate((0.1, 0.55, 0.9, None))
    ]
    route = PlannedRoute("gat", 0.0, [], [], path, path.astype(float), 0.0, decisions)
    out = route_decisions(route, Resize((64, 64), (32, 32)), margin=0.15)
    assert [(d.uncertain, d.unlikely) for d in out] == [(False, True), (True, False), (False, False), (False, False)]
    assert [d.kind for d in out] == ["bifurcation", "crossing", "bifurcation", "bifurcation"]
    assert out[0].rc == pytest.approx((20.5, 40.5))  # model grid (32 px) -> image grid (64 px)
    assert out[0].decision == "branch right 45 deg"  # east, then south-east: a right turn on screen


def test_dicom_cine_frame_and_spacing_give_lengths_in_mm(tmp_path: Path) -> None:
    from test_io import _write_dicom

    image, mask = cross_image(64)
    frames = np.stack([np.full((64, 64), 3000), np.round(image * 4000), np.full((64, 64), 3500)]).astype(np.uint16)
    path = _write_dicom(tmp_path / "run.dcm", frames, PixelSpacing=[0.5, 0.5])
    pipe = Pipeline(Segmenter.from_run(darkness_run(tmp_path / "seg")), {}, planner="dijkstra")
    in_mm = pipe.plan(path, (6, 32), (49, 6), frame=1)
    assert in_mm.frame == 1 and in_mm.spacing == (0.5, 0.5) and in_mm.length_unit == "mm"
    in_px = Pipeline(None, {}, planner="dijkstra").plan(image, (6, 32), (49, 6), mask=mask)
    assert in_px.length_unit == "px" and in_mm.length == pytest.approx(0.5 * in_px.length, rel=0.02)


def test_pipelines_sharing_a_graph_cache_segment_each_image_once(tmp_path: Path) -> None:
    """Table III's methods share one cache per variant: the image is segmented once, and every pipeline plans on
    the same mask as it would alone."""
    image, mask = cross_image(64)
    seg = Segmenter.from_run(tiny_scarunet_run(tmp_path / "run") / "checkpoints" / "best.ckpt")
    calls = []

    def predict_probs(img):  # a "segmenter" that sees the vessels of cross_image
        calls.append(img.copy())
        return np.where(img < 0.5, 0.9, 0.1).astype(np.float32)

    seg.predict_probs = predict_probs
    cache: dict = {}
    shared = [Pipeline(seg, {}, planner=p, graph_cache=cache) for p in ("dijkstra", "heuristic")]
    routes = [p.plan(image, (6, 32), (49, 6)).route_pixels_rc for p in shared]
    assert len(calls) == 1
    alone = [
        Pipeline(seg, {}, planner=p).plan(image, (6, 32), (49, 6)).route_pixels_rc for p in ("dijkstra", "heuristic")
    ]
    assert len(calls) == 3  # no cache: each pipeline segments
    for a, b in zip(routes, alone):
        np.testing.assert_array_equal(a, b)
    other = image.copy()
    other[0, 0] = 0.79  # other bytes: segmented again
    shared[1].plan(other, (6, 32), (49, 6))
    assert len(calls) == 4
