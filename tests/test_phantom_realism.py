"""The realism statistics used to compare phantom images with ARCADE, on hand-computable inputs."""

from pathlib import Path

import numpy as np
import pytest

from angionav.data.phantom import generate_phantom, render_tubes
from angionav.data.phantom.realism import (
    summarise,
    vessel_contrast,
    vessel_fraction,
    vessel_widths_px,
    yolo_polygon_mask,
)
from angionav.data.phantom.stats import arcade_pairs, crossing_rows, crossing_sites, crossing_summary

ARCADE = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "arcade"


def test_width_of_a_straight_tube_is_its_diameter():
    t = np.linspace(10, 54, 45)
    _, mask = render_tubes([(np.stack([t, np.full_like(t, 31.5)], axis=1), np.full(45, 4.0))], (64, 64))
    widths = vessel_widths_px(mask)
    assert np.median(widths) == pytest.approx(8.0, abs=1.0)  # 8 px wide tube (+ distance-transform pixel)
    assert vessel_fraction(mask) == pytest.approx(mask.sum() / 64**2)


def test_contrast_is_relative_darkening_against_the_ring_around():
    image = np.full((40, 40), 0.8, np.float32)
    mask = np.zeros((40, 40), bool)
    mask[18:22, 5:35] = True
    image[mask] = 0.6
    assert vessel_contrast(image, mask) == pytest.approx((0.8 - 0.6) / 0.8)
    stats = summarise([(image, mask)])
    assert stats["images"] == 1 and stats["contrast"] == pytest.approx(0.25)


def test_yolo_polygons_are_filled_in_pixels(tmp_path):
    label = tmp_path / "1.txt"
    label.write_text("4 0.25 0.25 0.75 0.25 0.75 0.75 0.25 0.75\n")  # a square, normalised
    mask = yolo_polygon_mask(label, (64, 64))
    assert mask.sum() == 33 * 33  # cv2 fills both edges: rows and cols 16..48
    assert mask[32, 32] and not mask[10, 10]


def test_crossings_at_one_place_are_one_site():
    rc = np.array([[10.0, 10.0], [12.0, 11.0], [14.0, 12.0], [100.0, 100.0]])  # a chain of three, one apart
    assert crossing_sites(rc) == 2
    assert crossing_sites(rc, radius_px=1.0) == 4
    assert crossing_sites(np.zeros((0, 2))) == 0


def test_crossing_summary_counts_routes_and_images():
    rows = crossing_rows(range(3), {"size": 128})
    summary = crossing_summary(rows)
    assert summary["images"] == 3
    assert summary["crossings_mean"] == pytest.approx(np.mean([r["crossings"] for r in rows]))
    samples = [generate_phantom(seed, {"size": 128}) for seed in range(3)]
    through = sum(bool(r.crossings) for s in samples for r in s.routes)
    assert summary["routes_through_crossing"] == pytest.approx(through / sum(len(s.routes) for s in samples))


@pytest.mark.real_data
def test_arcade_statistics_are_in_the_expected_range():
    if not (ARCADE / "syntax" / "val").exists():
        pytest.skip(f"ARCADE not found at {ARCADE} (the shared data folder is absent)")
    stats = summarise(arcade_pairs(ARCADE, "val", limit=3))
    assert stats["images"] == 3
    assert 0.01 < stats["vessel_fraction"] < 0.1
    assert 3 < stats["width_median_px"] < 15 and 0.05 < stats["contrast"] < 0.5
