"""Case-by-case diagnosis of why the closed-loop controller fails to follow a correct skeleton route.

For each case (tuning seeds by default: ``angionav.sim.config.CLOSED_LOOP_TUNE_SEED_START``..), Dijkstra's
route from ``Pipeline`` on the phantom's mask (the shipped GAT's graph settings, 512 px planning grid, as in
``evaluate.py table=closed_loop``), and for every 3D bifurcation on the true route:

- where it lies on the skeleton route (arc px) and how far before the controller's junction for it;
- the rotation the controller would hold when the tip reaches the branch point on its first try, and
  whether the wire model (``SimTree.choose``) then takes the true route's branch ("first aim right");
- the same for the true route (the controller's ceiling).

Optionally (``--loop``) it also runs the loop with the exact tip (truth tracker) on the skeleton route and on
the true route, and says where the skeleton run's first wrong entry was and whether a junction was aimed there.
``--anchor`` gives the controller the mask (re-anchoring with :mod:`angionav.sim.anchor` and the
``skeleton_off_route_px`` band, as ``evaluate.py table=closed_loop`` does now); without it, the controller as it
was before (the skeleton's nodes, ``off_route_px``). ``--set`` / ``--anchor-set`` change controller / anchor
settings. ``--cache DIR`` keeps the planned routes between runs.

    PYTHONPATH=src python tools/diagnose_skeleton_junctions.py --cases 160 --loop [--anchor] [--csv out.csv]

Never run it on the held-out seeds (300000..) to tune anything.
"""

from __future__ import annotations

import argparse
import csv
import os
import pickle
from pathlib import Path

import numpy as np

from angionav.sim.config import CLOSED_LOOP_TUNE_SEED_START, ControllerConfig, RenderConfig, WireConfig


def plan_cases(n: int, seed_start: int, cache: Path | None):
    """[(case, roadmap, planned dict)] with the Dijkstra route, its junctions and their other branches."""
    from angionav.evaluation.closed_loop import closed_loop_cases, departure, planner_junction_branches
    from angionav.pipeline import Pipeline
    from angionav.reasoning.loading import Reasoner
    from angionav.sim.frames import phantom_config, phantom_roadmap

    render = RenderConfig()
    path = cache / f"plans_{seed_start}_{n}.pkl" if cache else None
    if path is not None and path.exists():
        with path.open("rb") as f:
            planned = pickle.load(f)
    else:
        planned = None
    cases = closed_loop_cases(n, seed_start, render, True)
    if planned is None:
        graph_cfg = Reasoner.from_run("models/phantom_gat").graph_cfg
        pipe = Pipeline(None, graph_cfg, None, planner="dijkstra", input_size=512)
        planned = []
        for case in cases:
            sample = phantom_roadmap(case.seed, phantom_config(render)).sample
            src = (float(case.true_route_rc[0][1]), float(case.true_route_rc[0][0]))
            tgt = (float(case.target_rc[1]), float(case.target_rc[0]))
            try:
                res = pipe.plan(sample.image, src, tgt, mask=sample.mask, spacing=tuple(sample.spacing))
            except Exception as err:  # noqa: BLE001
                planned.append({"error": str(err)})
                continue
            jr, jo = planner_junction_branches(res)
            planned.append(
                {
                    "route_rc": res.route_rc,
                    "junction_rcs": [np.asarray(j, np.float64) for j in jr],
                    "junction_others": jo,
                    "crossing_flags": [bool(d["is_crossing_predicted"]) for d in res.route.decisions],
                    "departure": departure(res.route_rc, case.true_route_rc),
                    "mask": res.mask,
                }
            )
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            with path.open("wb") as f:
                pickle.dump(planned, f)
    out = []
    for case, p in zip(cases, planned):
        out.append((case, phantom_roadmap(case.seed, phantom_config(render)), p))
    return out


def first_aims(ctrl, tree, case, route_rc):
    """For each 3D bifurcation on the true route: (its route arc px, controller junction arc px or None,
    theta held at the branch point, wanted vessel, chosen vessel)."""
    from angionav.evaluation.closed_loop import route_junctions
    from angionav.sim.polyline import densify

    wire = WireConfig()
    route = densify(np.asarray(route_rc, np.float64))
    arc = np.arange(len(route)) * 0.5
    rows = []
    for vid, k, want in route_junctions(tree, case):
        b_rc = tree.vessels[vid].points_rc[k]
        d = np.linalg.norm(route - b_rc, axis=1)
        s_b = float(arc[int(np.argmin(d))])
        ctrl.progress = s_b
        j = ctrl._next_junction()
        theta = 90.0
        if j is not None and j.s_px - s_b <= ctrl.cfg.approach_px:
            theta = ctrl._aim(j)
        got = tree.choose(vid, k, theta, wire.bend_deg, wire.lookahead_mm)[0]
        rows.append(
            {
                "vessel": vid,
                "index": k,
                "turn": want != vid,
                "s_branch": s_b,
                "dist_to_route": float(d.min()),
                "s_junction": None if j is None else j.s_px,
                "turn_deg": None if j is None else j.turn_deg,
                "theta": theta,
                "right": got == want,
            }
        )
    ctrl.progress = 0.0
    return rows


def make_controller(route_rc, junction_rcs, others, case, tree, ctrl_cfg, mask=None):
    from angionav.sim.controller import Controller

    wire = WireConfig()
    return Controller.create(
        route_rc,
        junction_rcs,
        case.target_rc,
        vars(ctrl_cfg),
        RenderConfig().frame_rate_hz,
        wire.bend_deg,
        wire.initial_rotation_deg,
        start_rc=tree.project(tree.point(case.chain[0], wire.start_mm))[0],
        junction_others=others,
        mask=mask,
    )


def run_loop(route_rc, junction_rcs, others, case, roadmap, tree, ctrl_cfg, mask=None):
    from angionav.sim.loop import run_episode
    from angionav.sim.tracker import TruthTracker
    from angionav.sim.wire import Guidewire

    wire_cfg = WireConfig()
    ctrl = make_controller(route_rc, junction_rcs, others, case, tree, ctrl_cfg, mask)
    junctions0 = [(j.s_px, j.hold_px) for j in ctrl.junctions]
    wire = Guidewire.create(tree, wire_cfg, seed=case.seed, root=case.chain[0])
    ep = run_episode(
        wire,
        ctrl,
        None,
        TruthTracker(wire),
        set(case.chain),
        case.target_3d,
        RenderConfig().frame_rate_hz,
        ctrl_cfg.max_time_s,
    )
    # the first wrong entry: was a controller junction aiming there?
    ep.first_wrong = "-"
    wrong = [e for e in wire.events if e.kind == "enter" and e.vessel not in set(case.chain)]
    if wrong:
        from angionav.sim.polyline import densify

        v = tree.vessels[wrong[0].vessel]
        b = tree.vessels[v.parent].points_rc[v.branch_index]
        route = densify(np.asarray(route_rc, np.float64))
        s_b = float(np.argmin(np.linalg.norm(route - b, axis=1))) * 0.5
        cover = [
            (s, h)
            for s, h in junctions0
            if s - ctrl_cfg.approach_px <= s_b <= max(s + ctrl_cfg.pass_px * 0.5, h if h is not None else -1)
        ]
        ep.first_wrong = f"v{wrong[0].vessel}@s{s_b:.0f}:" + ("covered" if cover else "uncovered")
    return ep


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", type=int, default=40)
    ap.add_argument("--seed-start", type=int, default=CLOSED_LOOP_TUNE_SEED_START)
    ap.add_argument("--cache", default=os.environ.get("ANGIONAV_DIAG_CACHE", ""), help="folder for planned routes")
    ap.add_argument("--loop", action="store_true", help="also run the loop with the exact tip")
    ap.add_argument("--anchor", action="store_true", help="re-anchor skeleton junctions (angionav.sim.anchor)")
    ap.add_argument("--only", type=int, nargs="*", default=None, help="seeds to run")
    ap.add_argument("--verbose", action="store_true")
    ap.add_argument("--csv", default="")
    ap.add_argument("--anchor-set", nargs="*", default=[], help="angionav.sim.anchor.AnchorSettings, key=value")
    ap.add_argument("--set", nargs="*", default=[], help="controller settings, key=value (e.g. off_route_px=7)")
    args = ap.parse_args()
    if args.seed_start < CLOSED_LOOP_TUNE_SEED_START:
        print("warning: these are not the tuning seeds")
    import yaml

    from angionav.evaluation.closed_loop import true_junction_branches
    from angionav.sim.wire import SimTree

    overrides = {k: yaml.safe_load(v) for k, v in (kv.split("=", 1) for kv in args.set)}
    if args.anchor_set:
        import angionav.sim.anchor as anchor

        extra = {k: yaml.safe_load(v) for k, v in (kv.split("=", 1) for kv in args.anchor_set)}
        anchor.DEFAULT_SETTINGS = anchor.AnchorSettings(**{**vars(anchor.DEFAULT_SETTINGS), **extra})
    ctrl_cfg = ControllerConfig(**{"anchor_junctions": args.anchor, **overrides})
    cache = Path(args.cache) if args.cache else None
    out_rows = []
    totals = {"cases": 0, "skel_right": 0, "true_right": 0, "junctions": 0, "skel_ok": 0, "true_ok": 0}
    for case, roadmap, p in plan_cases(args.cases, args.seed_start, cache):
        if args.only and case.seed not in args.only:
            continue
        if "error" in p or p["departure"] is not None:
            continue  # the route leaves the true vessels: nothing to follow
        sample = roadmap.sample
        tree = SimTree.from_sample(sample)
        jr, jo = p["junction_rcs"], p["junction_others"]
        mask = p["mask"] if args.anchor else None
        skel = make_controller(p["route_rc"], jr, jo, case, tree, ctrl_cfg, mask)
        tjr, tjo = true_junction_branches(sample, case)
        true = make_controller(case.true_route_rc, tjr, tjo, case, tree, ctrl_cfg)
        a_s = first_aims(skel, tree, case, p["route_rc"])
        a_t = first_aims(true, tree, case, case.true_route_rc)
        row = {
            "seed": case.seed,
            "junctions": len(a_s),
            "turns": sum(r["turn"] for r in a_s),
            "skel_first_right": sum(r["right"] for r in a_s),
            "true_first_right": sum(r["right"] for r in a_t),
            "lag_px": ";".join(
                "-" if r["s_junction"] is None else f"{r['s_junction'] - r['s_branch']:.0f}" for r in a_s
            ),
        }
        if args.verbose:
            for rs, rt in zip(a_s, a_t):
                print(
                    f"  {case.seed} v{rs['vessel']}@{rs['index']} turn={rs['turn']} d={rs['dist_to_route']:.1f} "
                    f"skel: s_b={rs['s_branch']:.0f} s_j={rs['s_junction']} turn={rs['turn_deg']} "
                    f"th={rs['theta']:.0f} ok={rs['right']} | true: turn={rt['turn_deg']} th={rt['theta']:.0f} "
                    f"ok={rt['right']}"
                )
        totals["cases"] += 1
        totals["junctions"] += len(a_s)
        totals["skel_right"] += row["skel_first_right"]
        totals["true_right"] += row["true_first_right"]
        if args.loop:
            ep_s = run_loop(p["route_rc"], jr, jo, case, roadmap, tree, ctrl_cfg, mask)
            ep_t = run_loop(case.true_route_rc, tjr, tjo, case, roadmap, tree, ctrl_cfg)
            row.update(
                skel_success=ep_s.success,
                skel_status=ep_s.status,
                skel_retractions=ep_s.retractions,
                skel_first_wrong=ep_s.first_wrong,
                true_success=ep_t.success,
                true_status=ep_t.status,
            )
            totals["skel_ok"] += ep_s.success
            totals["true_ok"] += ep_t.success
        print(row, flush=True)
        out_rows.append(row)
    print(totals)
    if args.csv and out_rows:
        keys = sorted({k for r in out_rows for k in r})
        with open(args.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=keys)
            w.writeheader()
            w.writerows(out_rows)


if __name__ == "__main__":
    main()
