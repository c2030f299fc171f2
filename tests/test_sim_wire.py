"""The guidewire simulator: branch selection by the J-tip's rotation, crossings, retraction, determinism."""

import numpy as np
import pytest

from angionav.sim.controller import aim_rotation_deg
from angionav.sim.synthetic import ap_carm, crossing_tree, side_branch_tree, two_branch_tree
from angionav.sim.wire import Guidewire, SimTree

EXACT = {"tip_slip": 0.0, "rotation_backlash_deg": 0.0, "rotation_noise_deg": 0.0}


def _push(tree, theta, mm=80.0, **extra):
    wire = Guidewire.create(tree, {**EXACT, "initial_rotation_deg": theta, **extra})
    wire.advance(mm)
    return wire


@pytest.mark.parametrize("side", ["left", "right"])
def test_enters_side_branch_only_when_bent_towards_it(side):
    carm = ap_carm()
    tree = SimTree(side_branch_tree(side, carm), carm)
    towards, away = (0.0, 180.0) if side == "left" else (180.0, 0.0)
    for delta in (-40.0, 0.0, 40.0):
        assert _push(tree, towards + delta).chain == [0, 1]
        assert _push(tree, away + delta).chain == [0]
    # the child really is on that side of the monitor (rows grow downwards)
    end_row = tree.vessels[1].points_rc[-1, 0]
    assert (end_row < 127.5) == (side == "left")


def test_split_goes_left_or_right_with_the_rotation():
    carm = ap_carm()
    tree = SimTree(two_branch_tree(carm), carm)
    for theta in (0.0, 30.0, 60.0, -30.0):
        assert _push(tree, theta).chain == [0, 1]
    for theta in (120.0, 150.0, 180.0, 210.0):
        assert _push(tree, theta).chain == [0, 2]


def test_controller_aim_enters_the_commanded_branch():
    """The rotation the controller's model picks for a turn enters that branch (either side, several angles)."""
    carm = ap_carm()
    for angle in (30.0, 45.0, 70.0):
        for side, sign in (("left", 1), ("right", -1)):
            tree = SimTree(side_branch_tree(side, carm, angle), carm)
            theta = aim_rotation_deg(sign * angle, 45.0, 12.0)
            assert _push(tree, theta).chain == [0, 1], (angle, side, theta)
            assert _push(tree, aim_rotation_deg(0.0, 45.0, 12.0)).chain == [0], (angle, side)


def test_stays_in_own_vessel_at_an_x_crossing_whatever_the_rotation():
    carm = ap_carm()
    vessels = crossing_tree(carm)
    tree = SimTree(vessels, carm)
    # the two vessels do cross in 2D
    a, b = vessels[0].points_rc, vessels[1].points_rc
    assert np.min(np.linalg.norm(a[:, None] - b[None], axis=2)) < 1.0
    for theta in np.arange(0.0, 360.0, 30.0):
        wire = _push(tree, theta, 95.0, tip_slip=0.2, rotation_backlash_deg=20.0)
        assert wire.chain == [0]
        assert wire.s > 60.0  # well past the crossing at x = 5 mm (s = 55 mm)
        assert not wire.events


def test_retract_leaves_the_branch_and_the_next_push_chooses_again():
    carm = ap_carm()
    tree = SimTree(two_branch_tree(carm), carm)
    wire = _push(tree, 0.0)
    assert wire.chain == [0, 1]
    wire.advance(-20.0)
    assert wire.chain == [0, 1]
    wire.advance(-40.0)
    assert wire.chain == [0]
    wire.rotate(180.0)
    wire.advance(40.0)
    assert wire.chain == [0, 2]
    assert [e.kind for e in wire.events] == ["enter", "exit", "enter"]
    wire.advance(-500.0)
    assert wire.chain == [0] and wire.s == 0.0 and wire.stalled


def test_distal_end_stops_the_tip():
    carm = ap_carm()
    tree = SimTree(two_branch_tree(carm), carm)
    wire = _push(tree, 0.0, 500.0)
    assert wire.stalled and wire.s == pytest.approx(tree.length(1))


def test_backlash_dead_band_and_determinism():
    carm = ap_carm()
    tree = SimTree(two_branch_tree(carm), carm)
    wire = Guidewire.create(tree, {**EXACT, "rotation_backlash_deg": 20.0})
    wire.rotate(30.0)
    assert wire.theta_deg == pytest.approx(90.0 + 30.0 - 10.0)
    wire.rotate(-15.0)  # reversing inside the band does not move the tip
    assert wire.theta_deg == pytest.approx(110.0)
    wire.rotate(-15.0)
    assert wire.theta_deg == pytest.approx(100.0)

    def run(seed):
        w = Guidewire.create(tree, {"tip_slip": 0.3, "rotation_noise_deg": 5.0}, seed=seed)
        for k in range(12):
            w.rotate(40.0 * (-1) ** k)
            w.advance(4.0)
        return w.tip_3d(), w.theta_deg

    assert np.array_equal(run(3)[0], run(3)[0]) and run(3)[1] == run(3)[1]
    assert not np.array_equal(run(3)[0], run(4)[0])


def test_slip_shortens_moves():
    carm = ap_carm()
    tree = SimTree(two_branch_tree(carm), carm)
    wire = Guidewire.create(tree, {**EXACT, "tip_slip": 0.5, "start_mm": 0.0}, seed=1)
    wire.advance(10.0)
    assert 5.0 <= wire.s < 10.0
