"""A route reaches the points it was asked for: its ends are joined to them through the lumen where the
centreline stops short (a vessel's tip is lost to thinning and spur pruning)."""

from __future__ import annotations

import numpy as np
import pytest

from angionav.pipeline import Pipeline
from angionav.planning.route_ends import lumen_path


def tube(shape=(40, 120), rows=(16, 25), cols=(6, 110)) -> tuple[np.ndarray, np.ndarray]:
    """A bright image with a dark horizontal tube (10 px wide) and its mask."""
    mask = np.zeros(shape, dtype=bool)
    mask[rows[0] : rows[1], cols[0] : cols[1]] = True
    image = np.where(mask, 0.2, 0.9).astype(np.float32)
    return image, mask


def test_route_reaches_a_target_at_the_vessel_tip():
    image, mask = tube()
    result = Pipeline(None, {}, planner="dijkstra").plan(image, (10, 20), (108, 20), mask=mask)
    px = result.route_pixels_rc
    # the skeleton ends about a radius short of the tube's end; the route goes on to the target, inside the lumen
    assert np.linalg.norm(px[-1] - (20, 108)) <= 1.0 and np.linalg.norm(result.route_rc[-1] - (20, 108)) <= 1.0
    assert np.linalg.norm(px[0] - (20, 10)) <= 1.0
    assert mask[px[:, 0], px[:, 1]].all() and np.abs(np.diff(px, axis=0)).max() <= 1
    assert result.length == pytest.approx(98.0, abs=2.0) and result.off_mask == []


def test_lumen_path_stays_in_the_lumen_and_refuses_detours():
    _, mask = tube()
    path = lumen_path(mask, np.array([20, 100]), (23.0, 109.0))
    assert path is not None and tuple(path[0]) == (20, 100) and tuple(path[-1]) == (23, 109)
    assert mask[path[:, 0], path[:, 1]].all()
    assert lumen_path(mask, np.array([20, 100]), (20.4, 100.6)) is None  # already there
    # a point 2 px off the mask: through the lumen to its nearest mask pixel, then a straight step off
    off = lumen_path(mask, np.array([20, 100]), (26.0, 108.0))
    assert (
        tuple(off[-1]) == (26, 108)
        and mask[off[:-2, 0], off[:-2, 1]].all()
        and not mask[off[-2:, 0], off[-2:, 1]].any()
    )
    assert lumen_path(mask, np.array([20, 100]), (35.0, 108.0)) is None  # 10 px off the mask: not a join
    # a U: the lumen path round the bend is far longer than the gap across it, so no join
    u = np.zeros((60, 60), dtype=bool)
    u[5:15, 5:55] = u[5:55, 45:55] = u[45:55, 5:55] = True
    assert lumen_path(u, np.array([10, 10]), (50.0, 10.0)) is None


def test_off_mask_reach_of_the_join_is_in_image_pixels_on_a_resized_grid():
    # 2x model grid: a target 3 image px below the tube's last row (5 model px off the resized mask, 2.5 image px)
    # is within gaps.extend_near_px (3 image px), so it is snapped, not extended, and the join must reach it
    image, mask = tube(shape=(40, 120), rows=(16, 23), cols=(6, 110))
    target = (100.0, 25.0)  # (x, y); the tube's last row is 22
    result = Pipeline(None, {}, planner="dijkstra", input_size=240).plan(image, (10, 19), target, mask=mask)
    end = result.route_rc[-1]
    assert np.linalg.norm(end - (25.0, 100.0)) <= 1.0, end
    # with a reach of 3 model px (1.5 image px here) there is no join
    big = np.kron(mask, np.ones((2, 2), bool))
    assert lumen_path(big, np.array([39, 200]), (50.0, 200.0), 3.0) is None
    assert lumen_path(big, np.array([39, 200]), (50.0, 200.0), 6.0) is not None
