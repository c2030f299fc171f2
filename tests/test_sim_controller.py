"""The controller's mechanics: progress along a foreshortened vessel, aiming away from a branch not taken,
retries going back to an earlier junction, and the closed-loop failure labels."""

import numpy as np
import pytest

from angionav.evaluation.closed_loop import (
    ClosedLoopCase,
    departure,
    failure_reason,
    true_junction_branches,
    unreachable_junctions,
)
from angionav.sim.config import SimConfigError
from angionav.sim.controller import Controller, aim_between_deg, projected_bend_deg
from angionav.sim.synthetic import ap_carm, side_branch_tree, two_branch_tree
from angionav.sim.wire import Guidewire, SimTree

EXACT = {"tip_slip": 0.0, "rotation_backlash_deg": 0.0, "rotation_noise_deg": 0.0}


def _straight(length_px=120.0):
    return np.stack([np.full(int(length_px) + 1, 50.0), np.arange(int(length_px) + 1, dtype=float)], axis=1)


def test_slow_progress_along_a_foreshortened_vessel_is_not_a_wrong_entry():
    """A vessel running along the ray: 10 mm of wire move the tip only a few px. Progress is counted once it
    adds up to 1 px, not only when a single frame gains more than the route's 0.5 px sampling."""
    route = _straight()
    ctrl = Controller.create(route, [], route[-1], {}, 15.0, 45.0)
    tip = route[0].copy()
    states = []
    for _ in range(300):
        cmd = ctrl.step(tip)
        states.append(cmd.state)
        tip = tip + np.array([0.0, 0.15])  # 0.15 px per frame whatever the push
    assert "retract" not in states and ctrl.retractions == 0, states[-5:]


def test_aim_turns_the_bend_away_from_a_branch_that_leaves_at_a_small_angle():
    # straight on past a branch 4 deg to the left: the full bend to the right (180), not theta 90
    assert aim_between_deg(0.0, [4.0], 45.0) == 180.0
    assert aim_between_deg(0.0, [-4.0], 45.0) == 0.0
    # into a branch 30 deg right with the parent going on straight: bend right of the half-way line
    theta = aim_between_deg(-30.0, [0.0], 45.0)
    assert projected_bend_deg(theta, 45.0) < -15.0


def test_controller_uses_the_branches_not_taken():
    route = _straight()
    other = np.stack([50.0 - np.arange(0, 30, dtype=float) * np.sin(np.radians(5)), 60.0 + np.arange(30.0)], axis=1)
    ctrl = Controller.create(route, [route[60]], route[-1], {}, 15.0, 45.0, junction_others=[[other]])
    assert ctrl.junctions[0].others_deg and ctrl.junctions[0].others_deg[0] > 0  # the branch leaves to the left
    assert ctrl.junctions[0].theta_deg == 180.0  # bend to the right, away from it
    plain = Controller.create(route, [route[60]], route[-1], {}, 15.0, 45.0)
    assert plain.junctions[0].theta_deg == 90.0


def test_used_up_junction_sends_the_retry_back_to_the_one_before():
    route = _straight()
    ctrl = Controller.create(route, [route[30], route[80]], route[-1], {"retry_aims": ["side", 45]}, 15.0, 45.0)
    first, second = ctrl.junctions
    ctrl.peak = ctrl.progress = 100.0
    ctrl._wrong_entry()
    ctrl._wrong_entry()
    assert (first.retries, second.retries) == (0, 2)
    ctrl.state, ctrl.peak = "advance", 100.0
    ctrl._wrong_entry()  # the second junction's aims are used up: back to the first; the second starts again
    assert (first.retries, second.retries) == (1, 0) and ctrl.state == "retract"
    first.retries, second.retries = 2, 2
    ctrl.state = "advance"
    ctrl._wrong_entry()
    assert ctrl.state == "gave_up"


def test_numeric_retry_aims_and_bad_names():
    route = _straight()
    ctrl = Controller.create(route, [route[60]], route[-1], {"retry_aims": [135, "back"]}, 15.0, 45.0)
    j = ctrl.junctions[0]
    j.retries = 1
    assert ctrl._aim(j) == 135.0
    j.retries = 2
    assert ctrl._aim(j) == 270.0
    with pytest.raises(SimConfigError, match="retry_aims"):
        Controller.create(route, [], route[-1], {"retry_aims": ["sideways"]}, 15.0, 45.0)


def _case(tree, chain, target_index):
    v = tree.vessels[chain[-1]]
    path = np.concatenate(
        [tree.vessels[0].points_rc[: tree.vessels[chain[1]].branch_index + 1], v.points_rc[1 : target_index + 1]]
        if len(chain) > 1
        else [v.points_rc[: target_index + 1]]
    )
    return ClosedLoopCase(
        "synthetic", 0, chain, target_index, v.points_rc[target_index], v.points_3d[target_index], path, 0
    )


class _Sample:
    def __init__(self, vessels):
        self.vessels = vessels


def test_true_junction_branches_and_reachability_on_synthetic_trees():
    carm = ap_carm()
    vessels = side_branch_tree("left", carm)
    tree = SimTree(vessels, carm)
    into = _case(tree, [0, 1], len(vessels[1].points_rc) - 1)
    rcs, others = true_junction_branches(_Sample(vessels), into)
    assert len(rcs) == 1 and len(others[0]) == 1  # the parent's continuation is the branch not taken
    assert np.allclose(others[0][0][0], vessels[0].points_rc[100])
    past = _case(tree, [0], len(vessels[0].points_rc) - 1)
    rcs, others = true_junction_branches(_Sample(vessels), past)
    assert len(rcs) == 1 and np.allclose(others[0][0], vessels[1].points_rc)  # the child is not taken
    assert unreachable_junctions(tree, into, 45.0, 2.0) == 0
    split = two_branch_tree(carm)
    tree2 = SimTree(split, carm)
    assert unreachable_junctions(tree2, _case(tree2, [0, 2], len(split[2].points_rc) - 1), 45.0, 2.0) == 0


def test_a_branch_no_rotation_enters_is_unreachable():
    """A child that doubles back in 2D (170 deg from the parent's way on) is never the best match of the bent
    tip's projected direction: the wire model cannot enter it, and the case says so."""
    carm = ap_carm()
    vessels = side_branch_tree("left", carm, angle_deg=170.0)
    tree = SimTree(vessels, carm)
    for theta in range(0, 360, 30):
        wire = Guidewire.create(tree, {**EXACT, "initial_rotation_deg": float(theta)})
        wire.advance(80.0)
        assert wire.chain == [0]
    assert unreachable_junctions(tree, _case(tree, [0, 1], len(vessels[1].points_rc) - 1), 45.0, 2.0) == 1


def test_departure_and_failure_labels():
    truth = _straight()
    assert departure(truth + [1.0, 0.0], truth) is None  # a skeleton route 1 px off is the true route
    beside = truth.copy()
    beside[40:70, 0] += 6.0  # 6 px beside the centreline for a while (a merged mask), then back
    assert departure(beside, truth) is None
    off = np.concatenate([truth[:61], np.stack([50.0 + np.arange(1, 40, dtype=float), np.full(39, 60.0)], 1)])
    dep = departure(off, truth)
    assert dep is not None and np.linalg.norm(dep - [53.0, 60.0]) < 2.0
    base = {"success": False, "status": "gave_up", "departure_rc": list(dep), "final_chain": [0]}
    assert failure_reason(base, {0}, [np.array([51.0, 61.0])], []) == "route_off_at_crossing"
    assert failure_reason(base, {0}, [], [np.array([50.0, 58.0])]) == "route_off_at_bifurcation"
    assert failure_reason(base, {0}, [], []) == "route_off_elsewhere"
    follow = {**base, "departure_rc": None}
    assert failure_reason({**follow, "unreachable_junctions": 1}, {0}, [], []) == "unreachable"
    assert failure_reason({**follow, "track_miss_rate": 0.5}, {0}, [], []) == "tracking_miss"
    assert failure_reason({**follow, "final_chain": [0, 3]}, {0}, [], []) == "wrong_vessel"
    assert failure_reason({**follow, "status": "timeout"}, {0}, [], []) == "timeout"
    assert failure_reason(follow, {0}, [], []) == "other"
    assert failure_reason({**follow, "success": True}, {0}, [], []) is None
