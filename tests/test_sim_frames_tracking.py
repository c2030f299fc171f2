"""Frames of the wire in the phantom, and the learned tip tracker on them."""

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from angionav.data.phantom.generate import generate_phantom
from angionav.sim.config import TRACKER_HELDOUT_SEED_START
from angionav.sim.frames import FrameRenderer, phantom_roadmap, save_gif, save_png_sequence
from angionav.sim.tracker import TipTracker, heatmap_target, peak, random_wire_state
from angionav.sim.wire import Guidewire, SimTree

MODEL = Path(__file__).resolve().parents[1] / "models" / "tip_tracker"
CFG = {"size": 128, "difficulty": 0.5}


def test_roadmap_rebuilds_the_phantom_exactly():
    """The noise-free intensity plus the phantom's own detector model gives generate_phantom's image bit for bit."""
    roadmap = phantom_roadmap(123, CFG)
    rng = np.random.default_rng()
    rng.bit_generator.state = roadmap.rng_state
    assert np.array_equal(roadmap.finish(roadmap.intensity, rng), generate_phantom(123, CFG).image)


def test_wire_is_dark_along_its_path_and_frames_differ_in_noise(tmp_path):
    roadmap = phantom_roadmap(7, CFG)
    tree = SimTree.from_sample(roadmap.sample)
    wire = Guidewire.create(tree, {"tip_slip": 0.0}, seed=0)
    wire.advance(40.0)
    renderer = FrameRenderer(roadmap, {"size": 128}, seed=0)
    trans = renderer.wire_transmission(wire.polyline_3d())
    rc = np.round(tree.project(wire.polyline_3d())).astype(int)
    on = trans[rc[:, 0].clip(0, 127), rc[:, 1].clip(0, 127)]
    assert np.median(on) < 0.8 and trans.max() == 1.0
    tip = np.round(wire.tip_rc()).astype(int)
    assert trans[tip[0], tip[1]] < np.median(on)  # the distal coil is denser
    a, b = renderer.render(wire.polyline_3d()), renderer.render(wire.polyline_3d())
    assert a.shape == (128, 128) and not np.array_equal(a, b)
    paths = save_png_sequence([a, b], tmp_path / "png")
    gif = save_gif([a, b, a], tmp_path / "run.gif", 15.0)
    assert len(paths) == 2 and np.asarray(Image.open(paths[0])).shape == (128, 128)
    assert Image.open(gif).n_frames == 3


def test_peak_is_subpixel():
    prob = heatmap_target((32, 32), np.array([10.3, 20.6]), 1.5)
    rc, mass = peak(prob)
    assert np.allclose(rc, [10.3, 20.6], atol=0.15) and 0.5 < mass <= 1.0


@pytest.mark.skipif(not (MODEL / "model.pt").is_file(), reason="no shipped tip tracker (models/tip_tracker)")
def test_shipped_tracker_finds_the_tip_within_a_few_px():
    tracker = TipTracker.load(MODEL)
    size = int(tracker.config["training"]["render"]["size"])
    rng = np.random.default_rng(5)
    errors = []
    for seed in range(TRACKER_HELDOUT_SEED_START + 500, TRACKER_HELDOUT_SEED_START + 504):  # never trained on
        roadmap = phantom_roadmap(seed, {"size": size, "difficulty": 0.5})
        tree = SimTree.from_sample(roadmap.sample)
        renderer = FrameRenderer(roadmap, {"size": size}, seed=seed)
        for _ in range(3):
            wire = random_wire_state(tree, rng)
            truth = wire.tip_rc()
            tracker.reset()
            found = tracker.track(renderer.render(wire.polyline_3d()), truth + rng.normal(0, 3.0, 2))
            errors.append(float(np.linalg.norm(found.rc - truth)))
    assert np.median(errors) < 2.0, errors
    assert np.mean(np.array(errors) < 5.0) >= 0.75, errors
