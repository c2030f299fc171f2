"""Re-anchoring a skeleton route's junctions to where the vessel mask splits (angionav.sim.anchor)."""

from __future__ import annotations

import numpy as np
import pytest

from angionav.sim.anchor import AnchorSettings, anchor_junctions, find_split, lumen_widths
from angionav.sim.config import ControllerConfig, SimConfigError
from angionav.sim.controller import Controller, densify, signed_turn_deg


def _tube(mask: np.ndarray, a, b, radius: float) -> None:
    """Paint the pixels within ``radius`` of segment a-b (row, col)."""
    rr, cc = np.mgrid[: mask.shape[0], : mask.shape[1]]
    p = np.stack([rr, cc], axis=-1).astype(np.float64)
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    d = b - a
    t = np.clip(((p - a) @ d) / (d @ d), 0.0, 1.0)
    mask |= np.linalg.norm(p - (a + t[..., None] * d), axis=-1) <= radius


def _y_case(half_angle_deg: float = 12.0, radius: float = 3.0):
    """A parent tube along the columns to the branch point B, two branches leaving it at +- ``half_angle``;
    the route follows the upper branch. Returns mask, B, route, skeleton junction J, other branch polyline,
    and the two branch directions."""
    mask = np.zeros((120, 200), dtype=bool)
    b = np.array([60.0, 80.0])
    a = np.radians(half_angle_deg)
    up, down = np.array([-np.sin(a), np.cos(a)]), np.array([np.sin(a), np.cos(a)])
    _tube(mask, (60.0, 5.0), b, radius)
    _tube(mask, b, b + 110 * up, radius)
    _tube(mask, b, b + 110 * down, radius)
    # where a skeleton of the merged blob splits: the two tubes' inner walls part r / sin(half angle) along
    j = b + radius / np.sin(a) * np.array([0.0, 1.0])
    route = np.concatenate(
        [densify(np.array([[60.0, 5.0], b])), densify(np.array([b, j])), densify(np.array([j, b + 100 * up]))]
    )
    other = densify(np.array([j, b + 100 * down]))
    return mask, b, route, j, other, up, down


def test_lumen_width_of_a_straight_tube_is_its_diameter():
    mask = np.zeros((40, 80), dtype=bool)
    _tube(mask, (20.0, 0.0), (20.0, 79.0), 3.0)
    route = densify(np.array([[20.0, 5.0], [20.0, 70.0]]))
    w = lumen_widths(mask, route)
    assert np.all(np.abs(w[4:-4] - 6.0) <= 1.0)
    assert lumen_widths(mask, route + [15.0, 0.0]).max() == 0.0  # off the mask


def test_find_split_walks_back_through_the_widening_to_the_single_tube():
    widths = np.concatenate([np.full(60, 6.0), np.linspace(6.0, 12.0, 40), [14.0, 14.0]])
    i = find_split(widths, len(widths) - 1, AnchorSettings())
    assert 56 <= i <= 68  # the widening starts at 60 (0.5 px samples: within 4 px)


@pytest.mark.parametrize("half_angle", [8.0, 12.0, 20.0, 35.0])
def test_split_lies_within_a_few_px_of_the_true_branch_point(half_angle):
    mask, b, route, j, other, up, down = _y_case(half_angle)
    (anchored,) = anchor_junctions(route, [j], [[other]], mask)
    lag = np.linalg.norm(j - b)  # the skeleton junction lies past the branch point: 22 px at 8 deg, 5 at 35
    # the split: where the width has grown by tol_px (1 px), 1 / (2 tan(half angle)) px past the branch point
    assert np.linalg.norm(anchored.rc - b) <= min(7.0, 0.5 * lag)
    assert anchored.skeleton_s_px > anchored.s_px
    # the branch directions from the split are the two lumens' (not the skeleton's between them)
    d_out = anchored.out_rc - anchored.rc
    assert np.degrees(np.arccos(d_out @ up / np.linalg.norm(d_out))) < 10.0
    (pt,) = [p for p in anchored.others_rc if p is not None]
    d_other = pt - anchored.rc
    assert np.degrees(np.arccos(d_other @ down / np.linalg.norm(d_other))) < 10.0


def test_a_clean_t_junction_stays_where_it_is():
    mask = np.zeros((120, 120), dtype=bool)
    _tube(mask, (60.0, 5.0), (60.0, 110.0), 3.0)
    _tube(mask, (60.0, 60.0), (115.0, 60.0), 3.0)
    route = densify(np.array([[60.0, 5.0], [60.0, 60.0], [110.0, 60.0]]))
    other = densify(np.array([[60.0, 60.0], [60.0, 110.0]]))
    (anchored,) = anchor_junctions(route, [np.array([60.0, 60.0])], [[other]], mask)
    assert np.linalg.norm(anchored.rc - [60.0, 60.0]) <= 4.0
    d_out = anchored.out_rc - anchored.rc
    assert signed_turn_deg(np.array([0.0, 1.0]), d_out / np.linalg.norm(d_out)) < -45.0  # a right turn


def test_controller_given_the_mask_aims_at_the_split_and_holds_to_the_skeleton_node():
    mask, b, route, j, other, up, down = _y_case(12.0)
    target = route[-1]
    plain = Controller.create(route, [j], target, None, 15.0, 45.0, junction_others=[[other]])
    anchored = Controller.create(route, [j], target, None, 15.0, 45.0, junction_others=[[other]], mask=mask)
    s_b = float(np.argmin(np.linalg.norm(plain.route - b, axis=1))) * 0.5
    (jp,), (ja,) = plain.junctions, anchored.junctions
    assert jp.s_px - s_b > 12.0 and abs(ja.s_px - s_b) <= 6.0
    assert ja.hold_px == pytest.approx(jp.s_px, abs=1.0)
    assert ja.turn_deg > 5.0 and ja.others_deg and ja.others_deg[0] < -5.0  # route left (up), other right
    # the aim holds from the split up to the skeleton node (the tubes are merged up to there)
    anchored.progress = (ja.s_px + jp.s_px) / 2
    assert anchored._next_junction() is ja
    assert anchored.off_route_px == ControllerConfig().skeleton_off_route_px
    assert plain.off_route_px == ControllerConfig().off_route_px
    off = Controller.create(
        route, [j], target, {"anchor_junctions": False}, 15.0, 45.0, junction_others=[[other]], mask=mask
    )
    assert off.junctions[0].s_px == pytest.approx(jp.s_px)


def test_skeleton_band_must_be_positive():
    with pytest.raises(SimConfigError, match="skeleton_off_route_px"):
        ControllerConfig(skeleton_off_route_px=0.0)
