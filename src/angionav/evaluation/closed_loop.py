"""The closed-loop benchmark: each planner's route followed by the simulated robot on held-out phantom cases.

``python evaluate.py table=closed_loop [closed_loop.cases=40] [closed_loop.reasoning_run=models/phantom_gat]``
(settings: ``conf/closed_loop/default.yaml``). For every case (a phantom seed from ``CLOSED_LOOP_SEED_START``
whose chosen true route passes an apparent crossing) and every row, the route comes from
``angionav.pipeline.Pipeline`` on the angiogram (the phantom's vessel mask given, as in Table III's planning-alone
rows), then :func:`angionav.sim.loop.run_episode` renders frames, tracks the tip with the learned tracker and
lets the controller follow the route. Rows: the planners, plus two sanity rows: the true route given to the
controller (the controller's ceiling) and a controller that never rotates (on the true route: the trivial
baseline). Every row sees the same cases, wire noise and frame noise, so a row whose route (and junctions) is
identical to an earlier row's on a case reuses that run (``same_run_as`` in the per-case CSV): the loop is
deterministic, the result would be the same.

Columns: success (tip within 2 mm of the target, in the true route's vessels, judged from the 3D truth) with a
95 % Wilson interval, wrong entries and retractions per case, time to target (simulated s, median over successes),
tip tracking error (median and p95 px over all frames) and the tracker's miss rate (error > 5 px), and one
failure label per unsuccessful run (:func:`failure_reason`: the planned route leaves the true route at an apparent
crossing / a bifurcation / elsewhere, the target is unreachable under the wire model, tracking, wrong vessel,
timeout, other) counted per row in ``fail_*``. The controller is given, at each junction, the branches the route
does not take there (:func:`true_junction_branches` from the roadmap, :func:`planner_junction_branches` from the
planner's graph). The controller's mechanics were tuned on seeds ``CLOSED_LOOP_TUNE_SEED_START``.., never on these.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import binomtest

from angionav.errors import AngionavError, ConfigError
from angionav.sim.config import (
    CLOSED_LOOP_SEED_START,
    CLOSED_LOOP_TUNE_SEED_START,  # noqa: F401  (named in the module doc)
    ControllerConfig,
    RenderConfig,
    SimConfigError,
    WireConfig,
    from_dict,
)

SANITY_ROWS = ("ground_truth_route", "never_rotate")
MISS_PX = 5.0
TARGET_TOLERANCE_PX = 3.0


@dataclass
class ClosedLoopCase:
    """One case: phantom ``seed``, the true vessel chain to the target, target point (3D and image px)."""

    id: str
    seed: int
    chain: list[int]
    target_index: int
    target_rc: np.ndarray
    target_3d: np.ndarray
    true_route_rc: np.ndarray
    crossings: int


def _route_to(sample, vessel: int, index: int) -> tuple[list[int], np.ndarray]:
    chain = [vessel]
    while sample.vessels[chain[0]].parent is not None:
        chain.insert(0, sample.vessels[chain[0]].parent)
    parts = []
    for i, vid in enumerate(chain):
        v = sample.vessels[vid]
        end = sample.vessels[chain[i + 1]].branch_index if i + 1 < len(chain) else index
        parts.append(v.points_rc[(0 if i == 0 else 1) : end + 1])
    return chain, np.concatenate(parts)


def case_for_target(sample, target_xy, seed: int, tolerance_px: float = TARGET_TOLERANCE_PX) -> ClosedLoopCase:
    """The case from the ostium to the centreline point nearest ``target_xy`` ([x, y] px); one-line error if that
    point is farther than ``tolerance_px`` (the target is off the tree)."""
    try:
        x, y = (float(v) for v in target_xy)
    except (TypeError, ValueError):
        raise SimConfigError(f"closed_loop.target_xy must be [x, y] in pixels, got {target_xy!r}") from None
    best = (np.inf, -1, -1)
    for v in sample.vessels:
        d = np.linalg.norm(v.points_rc - (y, x), axis=1)
        k = int(np.argmin(d))
        if d[k] < best[0]:
            best = (float(d[k]), v.id, k)
    dist, vid, k = best
    if dist > tolerance_px:
        raise SimConfigError(
            f"target [{x:g}, {y:g}] is {dist:.1f} px from the nearest vessel centreline of phantom "
            f"{seed} (limit {tolerance_px:g} px): place it on the tree"
        )
    chain, path = _route_to(sample, vid, k)
    v = sample.vessels[vid]
    return ClosedLoopCase(
        f"phantom-{seed}-xy{x:g},{y:g}", seed, chain, k, v.points_rc[k].copy(), v.points_3d[k].copy(), path, 0
    )


def closed_loop_cases(
    n: int, seed_start: int = CLOSED_LOOP_SEED_START, render: RenderConfig | None = None, only_crossing: bool = True
) -> list[ClosedLoopCase]:
    """``n`` cases, one per phantom seed from ``seed_start``: its true route passing the most apparent crossings
    (ties: the first), seeds without a crossing route skipped when ``only_crossing``."""
    from angionav.data.phantom.generate import generate_phantom
    from angionav.sim.frames import phantom_config

    cfg = phantom_config(render)
    cases, seed = [], int(seed_start)
    while len(cases) < n and seed < seed_start + 50 * max(n, 1):
        sample = generate_phantom(seed, cfg)
        routes = sorted(sample.routes, key=lambda r: -len(r.crossings))
        if routes and (routes[0].crossings or not only_crossing):
            r = routes[0]
            v = sample.vessels[r.target]
            k = len(v.points_rc) - 1
            cases.append(
                ClosedLoopCase(
                    f"phantom-{seed}-{r.target}",
                    seed,
                    list(r.vessels),
                    k,
                    v.points_rc[k].copy(),
                    v.points_3d[k].copy(),
                    r.path_rc.copy(),
                    len(r.crossings),
                )
            )
        seed += 1
    return cases


def true_junctions(sample, case: ClosedLoopCase) -> list[np.ndarray]:
    """Pixel positions of every bifurcation on the true route (where it turns and where it passes a branch)."""
    out = []
    for i, vid in enumerate(case.chain):
        last = case.target_index if i + 1 == len(case.chain) else sample.vessels[case.chain[i + 1]].branch_index
        for v in sample.vessels:
            if v.parent == vid and 0 < v.branch_index <= last:
                out.append(sample.vessels[vid].points_rc[v.branch_index])
    return out


def true_junction_branches(sample, case: ClosedLoopCase) -> tuple[list[np.ndarray], list[list[np.ndarray]]]:
    """:func:`true_junctions` with, for each, the roadmap's branches the true route does not take there: (K, 2)
    pixel polylines leaving the junction (a sibling vessel, or the parent's continuation past a side branch).
    This is what the angiogram's vessel map shows a robot; the controller aims away from them."""
    rcs, others = [], []
    for i, vid in enumerate(case.chain):
        parent = sample.vessels[vid]
        nxt = case.chain[i + 1] if i + 1 < len(case.chain) else None
        last = case.target_index if nxt is None else sample.vessels[nxt].branch_index
        for v in sample.vessels:
            if v.parent != vid or not 0 < v.branch_index <= last:
                continue
            k = v.branch_index
            taken = nxt if (nxt is not None and k == last) else vid
            branches = [
                c.points_rc for c in sample.vessels if c.parent == vid and c.branch_index == k and c.id != taken
            ]
            if taken != vid and k < len(parent.points_rc) - 1:
                branches.append(parent.points_rc[k:])
            rcs.append(parent.points_rc[k])
            others.append(branches)
    return rcs, others


def planner_junction_branches(result, radius_px: float = 8.0) -> tuple[list[np.ndarray], list[list[np.ndarray]]]:
    """The planner's junction decisions (image px) with, for each, the graph's branches the route does not take
    there: edges at the junction nodes within ``radius_px`` (model grid) of the decision, other than the edges in
    and out and the bridges inside the group, each oriented away from the junction (image px)."""
    from angionav.graph.types import JUNCTION

    g, resize = result.graph, result.resize
    rcs, others = [], []
    for d in result.route.decisions:
        rc = np.asarray(d["rc"], dtype=np.float64)
        near = {
            int(n)
            for n in np.flatnonzero(np.linalg.norm(g.node_rc - rc, axis=1) <= radius_px)
            if g.node_kind[n] == JUNCTION
        }
        used = {int(d["edge_in"]), int(d["edge_out"])}
        branches = []
        for n in sorted(near):
            for e in g.incident_edges(n):
                u, v = (int(x) for x in g.edges[e])
                if e in used or (u in near and v in near):
                    continue
                used.add(e)
                path = np.asarray(g.edge_paths[e], dtype=np.float64)
                branches.append(resize.rc_to_original(path if u == n else path[::-1]))
        rcs.append(resize.rc_to_original(rc))
        others.append(branches)
    return rcs, others


def departure(route_rc: np.ndarray, true_rc: np.ndarray, tol_px: float = 4.0, far_px: float = 8.0, min_px: float = 3.0):
    """Where ``route_rc`` leaves the true route: the last point within ``tol_px`` of it before a stretch (at
    least ``min_px`` long) farther than that which reaches more than ``far_px`` from it (the route runs in
    another vessel); None when it never does. A skeleton route a few px beside the centreline (where the mask
    merges two vessels) does not leave it."""
    from angionav.sim.polyline import densify

    route, truth = densify(np.asarray(route_rc, np.float64)), densify(np.asarray(true_rc, np.float64))
    if len(route) < 2 or len(truth) < 2:
        return None
    d = np.array([np.min(np.linalg.norm(truth - p, axis=1)) for p in route])
    off = np.concatenate([[False], d > tol_px, [False]])
    starts, ends = np.flatnonzero(np.diff(off.astype(int)) == 1), np.flatnonzero(np.diff(off.astype(int)) == -1)
    for i, j in zip(starts, ends):
        if (j - i) * 0.5 >= min_px and d[i:j].max() > far_px:
            return route[max(i - 1, 0)]
    return None


def route_junctions(tree, case: ClosedLoopCase):
    """Yield (vessel, point index, wanted vessel) for every 3D junction the true route passes, in order: the
    wanted vessel is the chain's next vessel at its branch point, else the vessel itself (straight on)."""
    for i, vid in enumerate(case.chain):
        nxt = case.chain[i + 1] if i + 1 < len(case.chain) else None
        last = case.target_index if nxt is None else tree.vessels[nxt].branch_index
        for k in tree.junctions(vid):
            if 0 < k <= last:
                yield vid, k, nxt if (nxt is not None and k == last) else vid


def unreachable_junctions(tree, case: ClosedLoopCase, bend_deg: float, lookahead_mm: float) -> int:
    """Junctions of the true route where no rotation of the J-tip (every 5 deg) takes the route's branch under
    the wire model (``SimTree.choose``): the target is out of the wire's reach whatever the controller does."""
    thetas = np.arange(0.0, 360.0, 5.0)
    return sum(
        all(tree.choose(vid, k, t, bend_deg, lookahead_mm)[0] != want for t in thetas)
        for vid, k, want in route_junctions(tree, case)
    )


FAILURES = (
    "route_off_at_crossing",
    "route_off_at_bifurcation",
    "route_off_elsewhere",
    "unreachable",
    "tracking_miss",
    "wrong_vessel",
    "timeout",
    "other",
)
"""Why an unsuccessful run failed, the first that applies (see :func:`failure_reason`)."""
NEAR_PX = 8.0
TRACKING_MISS_SHARE = 0.1


def failure_reason(record: dict, true_vessels: set[int], crossing_rcs, bifurcation_rcs) -> str | None:
    """One label per unsuccessful run (None on success), the first that applies:

    - ``route_off_at_crossing`` / ``_at_bifurcation`` / ``_elsewhere``: the planned route itself leaves the true
      route (:func:`departure` within ``NEAR_PX`` of an apparent crossing / of a 3D branch point / elsewhere,
      e.g. a skeleton shortcut); the wire, which stays in its 3D vessel, cannot follow it.
    - ``unreachable``: the true route has a junction no J-tip rotation takes (``unreachable_junctions``).
    - ``tracking_miss``: the tracker was off by more than ``MISS_PX`` on over ``TRACKING_MISS_SHARE`` of frames.
    - ``wrong_vessel``: the wire ended in a vessel off the true route (a wrong entry at a bifurcation that
      the retries did not undo, or one that runs beside the route in 2D, seen as arrived).
    - ``timeout``: the simulated time ran out in the true vessels; ``other``: stalled or gave up there.
    """
    if record["success"]:
        return None
    if record["status"] == "not_planned":
        return "not_planned"
    dep = record.get("departure_rc")
    if dep is not None:
        dep = np.asarray(dep, np.float64)
        near = lambda pts: len(pts) and float(np.min(np.linalg.norm(np.asarray(pts) - dep, axis=1))) <= NEAR_PX  # noqa: E731
        if near(crossing_rcs):
            return "route_off_at_crossing"
        return "route_off_at_bifurcation" if near(bifurcation_rcs) else "route_off_elsewhere"
    if record.get("unreachable_junctions", 0) > 0:
        return "unreachable"
    if record.get("track_miss_rate", 0.0) > TRACKING_MISS_SHARE:
        return "tracking_miss"
    if not set(record.get("final_chain", [])) <= set(true_vessels):
        return "wrong_vessel"
    return "timeout" if record["status"] == "timeout" else "other"


def wilson(k: int, n: int) -> tuple[float, float]:
    ci = binomtest(k, n).proportion_ci(method="wilson")
    return float(ci.low), float(ci.high)


def _planner_pipelines(planners, reasoning_run, planning_size: int | None, planner_options: Mapping | None):
    from angionav.pipeline import Pipeline

    reasoner = None
    if any(str(p).startswith("gat") for p in planners):
        if not reasoning_run:
            raise ConfigError(
                "the gat planners need closed_loop.reasoning_run (the shipped models/phantom_gat or a trained "
                "reasoning run)"
            )
        from angionav.reasoning.loading import Reasoner

        reasoner = Reasoner.from_run(reasoning_run)
        if "gat_ranked" in planners and reasoner.ranker is None:
            raise ConfigError(
                f"planner gat_ranked needs a reasoning run with a route_ranker.json ({reasoning_run} has none); "
                "drop it from closed_loop.planners"
            )
    graph_cfg = reasoner.graph_cfg if reasoner is not None else None
    return {
        p: Pipeline(
            None,
            graph_cfg,
            reasoner,
            planner=str(p),
            planner_options=dict(planner_options or {}),
            input_size=planning_size,
        )
        for p in planners
    }


def run_closed_loop(
    cases: int = 40,
    seed_start: int = CLOSED_LOOP_SEED_START,
    only_crossing: bool = True,
    planners=("dijkstra", "heuristic", "gat", "gat_transitions", "gat_ranked"),
    sanity=SANITY_ROWS,
    reasoning_run: str | None = "models/phantom_gat",
    planning_size: int | None = 512,
    planner_options: Mapping | None = None,
    tracker: str = "models/tip_tracker",
    sim: Mapping | None = None,
    render: Mapping | None = None,
    controller: Mapping | None = None,
    seed: int = 0,
    phantom_seed: int | None = None,
    target_xy=None,
    render_frames: int = 0,
    frames_dir: str = "outputs/closed_loop",
    gif_every: int = 2,
    log=print,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Run every row on every case; returns (rows, per_case). Arguments are ``conf/closed_loop/default.yaml``'s."""
    from angionav.sim.controller import Controller
    from angionav.sim.frames import FrameRenderer, phantom_config, phantom_roadmap, save_gif, save_png_sequence
    from angionav.sim.loop import run_episode
    from angionav.sim.tracker import TipTracker, TruthTracker
    from angionav.sim.wire import Guidewire, SimTree

    wire_cfg = from_dict(WireConfig, sim, "sim")
    render_cfg = from_dict(RenderConfig, render, "render")
    ctrl_cfg = from_dict(ControllerConfig, controller, "controller")
    unknown = [s for s in sanity if s not in SANITY_ROWS]
    if unknown:
        raise SimConfigError(f"unknown sanity rows {unknown}: choose from {', '.join(SANITY_ROWS)}")
    from angionav.planning import PLANNERS

    bad = [p for p in planners if p not in PLANNERS]
    if bad:
        raise SimConfigError(f"unknown planners {bad}: choose from {', '.join(PLANNERS)}")
    if int(cases) < 1 and phantom_seed is None:
        raise SimConfigError(f"closed_loop.cases must be >= 1, got {cases}")
    if (phantom_seed is None) != (target_xy is None):
        raise SimConfigError("give closed_loop.phantom_seed and closed_loop.target_xy together (one case)")
    if phantom_seed is not None:
        from angionav.data.phantom.generate import generate_phantom

        chosen = [
            case_for_target(
                generate_phantom(int(phantom_seed), phantom_config(render_cfg)), target_xy, int(phantom_seed)
            )
        ]
    else:
        chosen = closed_loop_cases(int(cases), int(seed_start), render_cfg, bool(only_crossing))
    pipelines = _planner_pipelines(planners, reasoning_run, planning_size, planner_options)
    learned = None if tracker == "truth" else TipTracker.load(tracker)
    rows_order = [*planners, *sanity]
    per_case: list[dict[str, Any]] = []
    for n_case, case in enumerate(chosen):
        roadmap = phantom_roadmap(case.seed, phantom_config(render_cfg))
        sample = roadmap.sample
        tree = SimTree.from_sample(sample)
        src_xy = (float(case.true_route_rc[0][1]), float(case.true_route_rc[0][0]))
        tgt_xy = (float(case.target_rc[1]), float(case.target_rc[0]))
        crossing_rcs = [np.asarray(c.rc, np.float64) for c in sample.crossings]
        bifurcation_rcs = [v.points_rc[0] for v in sample.vessels if v.parent is not None]
        n_unreachable = unreachable_junctions(tree, case, wire_cfg.bend_deg, wire_cfg.lookahead_mm)
        done: list[tuple[np.ndarray, list, bool, dict]] = []  # same route, same seeds: the same run
        for row in rows_order:
            record: dict[str, Any] = {
                "case": case.id,
                "seed": case.seed,
                "method": row,
                "crossings": case.crossings,
                "unreachable_junctions": n_unreachable,
            }
            if row in SANITY_ROWS:
                route_rc = case.true_route_rc
                junction_rcs, junction_others = true_junction_branches(sample, case)
                route_mask = None  # the true branch points: nothing to re-anchor
                record["departure_rc"] = None
            else:
                try:
                    result = pipelines[row].plan(
                        sample.image, src_xy, tgt_xy, mask=sample.mask, spacing=tuple(sample.spacing)
                    )
                except AngionavError as err:
                    record.update(status="not_planned", success=False, detail=str(err))
                    per_case.append({**record, "failure": failure_reason(record, set(), [], [])})
                    continue
                route_rc = result.route_rc
                junction_rcs, junction_others = planner_junction_branches(result)
                route_mask = result.mask  # the mask the route was planned on: junctions re-anchored to its splits
                dep = departure(route_rc, case.true_route_rc)
                record["departure_rc"] = None if dep is None else [float(dep[0]), float(dep[1])]
            rotate = ctrl_cfg.rotate and row != "never_rotate"
            junction_rcs = [np.asarray(j, dtype=np.float64) for j in junction_rcs]
            same = [
                d
                for d in done
                if d[2] == rotate
                and d[0].shape == np.shape(route_rc)
                and np.array_equal(d[0], route_rc)
                and len(d[1]) == len(junction_rcs)
                and all(np.array_equal(a, b) for a, b in zip(d[1], junction_rcs))
            ]
            if same:
                per_case.append(
                    {**same[0][3], **record, "failure": same[0][3]["failure"], "same_run_as": same[0][3]["method"]}
                )
                log(f"{case.id} {row:>18}: same route as {same[0][3]['method']}")
                continue
            ctrl = Controller.create(
                route_rc,
                junction_rcs,
                case.target_rc,
                {**vars(ctrl_cfg), "rotate": rotate},
                render_cfg.frame_rate_hz,
                wire_cfg.bend_deg,
                wire_cfg.initial_rotation_deg,
                start_rc=tree.project(tree.point(case.chain[0], wire_cfg.start_mm))[0],
                junction_others=junction_others,
                mask=route_mask,
            )
            run_seed = int(seed) * 1_000_003 + case.seed
            wire = Guidewire.create(tree, wire_cfg, seed=run_seed, root=case.chain[0])
            renderer = FrameRenderer(roadmap, render_cfg, wire_cfg.radius_mm, seed=run_seed)
            if learned is not None:
                learned.reset()
            trk = learned if learned is not None else TruthTracker(wire)
            keep = n_case < int(render_frames)
            ep = run_episode(
                wire,
                ctrl,
                renderer,
                trk,
                set(case.chain),
                case.target_3d,
                render_cfg.frame_rate_hz,
                ctrl_cfg.max_time_s,
                keep_frames=keep,
            )
            if keep:
                out = Path(frames_dir) / case.id / row
                save_png_sequence(ep.frames_kept, out)
                save_gif(ep.frames_kept, out / "run.gif", render_cfg.frame_rate_hz, every=gif_every)
            errs = ep.track_errors_px
            entry = {
                **record,
                "status": ep.status,
                "success": ep.success,
                "tip_error_mm": ep.tip_error_mm,
                "time_s": ep.time_s,
                "frames": ep.frames,
                "wrong_entries": ep.wrong_entries,
                "retractions": ep.retractions,
                "track_median_px": float(np.median(errs)),
                "track_p95_px": float(np.percentile(errs, 95)),
                "track_miss_rate": float(np.mean(errs > MISS_PX)),
                "final_chain": list(ep.final_chain),
                "track_errors": errs,
            }
            entry["failure"] = failure_reason(entry, set(case.chain), crossing_rcs, bifurcation_rcs)
            per_case.append(entry)
            done.append((np.array(route_rc, dtype=np.float64, copy=True), junction_rcs, rotate, entry))
            log(
                f"{case.id} {row:>18}: {ep.status:>8} success={ep.success} failure={entry['failure']} "
                f"wrong={ep.wrong_entries} "
                f"retract={ep.retractions} t={ep.time_s:.1f}s track median {np.median(errs):.2f}px"
            )
    rows = [summarise(row, [r for r in per_case if r["method"] == row]) for row in rows_order]
    for r in per_case:
        r.pop("track_errors", None)
    return rows, per_case


def summarise(method: str, records: list[dict[str, Any]]) -> dict[str, Any]:
    """One table row from the per-case records of one method."""
    n = len(records)
    k = sum(bool(r["success"]) for r in records)
    lo, hi = wilson(k, n) if n else (float("nan"), float("nan"))
    ran = [r for r in records if r["status"] != "not_planned"]
    errs = np.concatenate([r["track_errors"] for r in ran]) if ran else np.zeros(0)
    times = [r["time_s"] for r in ran if r["success"]]
    mean = lambda key: float(np.mean([r[key] for r in ran])) if ran else float("nan")  # noqa: E731
    return {
        "method": method,
        "cases": n,
        "successes": k,
        "success_rate": k / n if n else float("nan"),
        "success_lo": lo,
        "success_hi": hi,
        "not_planned": n - len(ran),
        "wrong_entries_per_case": mean("wrong_entries"),
        "retractions_per_case": mean("retractions"),
        "time_to_target_s": float(np.median(times)) if times else float("nan"),
        "track_median_px": float(np.median(errs)) if len(errs) else float("nan"),
        "track_p95_px": float(np.percentile(errs, 95)) if len(errs) else float("nan"),
        "track_miss_rate": float(np.mean(errs > MISS_PX)) if len(errs) else float("nan"),
        "frames": int(len(errs)),
        **{f"fail_{f}": sum(r.get("failure") == f for r in records) for f in ("not_planned", *FAILURES)},
    }


HEADERS = {
    "method": "Route",
    "success": "Success (2 mm, 3D truth) [95% CI]",
    "wrong": "Wrong entries / case",
    "retractions": "Retractions / case",
    "time": "Time to target (s)",
    "tracking": "Tip error median / p95 (px)",
    "miss": "Tracker miss rate",
    "failures": "Failures (route off at crossing / bifurcation / elsewhere; unreachable; tracking; wrong vessel; timeout; other)",
}
FAILURE_SHORT = {
    "not_planned": "not planned",
    "route_off_at_crossing": "route off at crossing",
    "route_off_at_bifurcation": "route off at bifurcation",
    "route_off_elsewhere": "route off elsewhere",
    "unreachable": "unreachable",
    "tracking_miss": "tracking",
    "wrong_vessel": "wrong vessel",
    "timeout": "timeout",
    "other": "other",
}


def failure_summary(row: Mapping[str, Any]) -> str:
    """ "route off at crossing 3, wrong vessel 1" from a row's ``fail_*`` counts ("–" when none failed)."""
    parts = [
        f"{short} {int(row.get('fail_' + key, 0))}" for key, short in FAILURE_SHORT.items() if row.get("fail_" + key)
    ]
    return ", ".join(parts) if parts else "–"


def write_closed_loop_table(
    rows,
    per_case,
    name: str = "closed_loop",
    out_dir: str | Path = "experiments/results",
    extra: Mapping[str, Any] | None = None,
) -> tuple[Path, Path]:
    """``<name>.csv`` (every field), ``<name>.tex`` (formatted) and ``<name>_cases.csv`` via the table writer."""
    import pandas as pd

    from angionav.evaluation.tables import write_table

    rows = [{**r, **dict(extra or {})} for r in rows]
    fmt = {
        "success": lambda r: (
            f"{r['successes']} / {r['cases']} ({100 * r['success_rate']:.1f}%) "
            f"[{100 * r['success_lo']:.1f}, {100 * r['success_hi']:.1f}]"
        ),
        "wrong": lambda r: f"{r['wrong_entries_per_case']:.2f}",
        "retractions": lambda r: f"{r['retractions_per_case']:.2f}",
        "time": lambda r: "–" if np.isnan(r["time_to_target_s"]) else f"{r['time_to_target_s']:.1f}",
        "tracking": lambda r: f"{r['track_median_px']:.2f} / {r['track_p95_px']:.2f}",
        "miss": lambda r: f"{100 * r['track_miss_rate']:.1f}%",
        "failures": failure_summary,
    }
    caption = (
        "Closed loop on held-out phantom cases with apparent crossings: success, wrong entries, retractions, "
        "median simulated time of the successes, the learned tracker's error and why the others failed; "
        "95% Wilson intervals."
    )
    paths = write_table(rows, name, out_dir, columns=list(HEADERS), headers=HEADERS, caption=caption, formatters=fmt)
    pd.DataFrame(per_case).to_csv(Path(out_dir) / f"{name}_cases.csv", index=False)
    return paths


def evaluate_closed_loop(cfg) -> tuple[Path, Path]:
    """``evaluate.py table=closed_loop``: run :func:`run_closed_loop` with ``cfg.closed_loop`` and write the table."""
    from omegaconf import OmegaConf

    import angionav
    from angionav.runs import git_commit

    opts = OmegaConf.to_container(cfg.closed_loop, resolve=True)
    commit = git_commit(Path(angionav.__file__).resolve().parent)  # the code that runs: read before it runs
    rows, per_case = run_closed_loop(**opts)
    extra = {
        "commit": commit,
        "tracker": str(opts.get("tracker")),
        "reasoning_run": str(opts.get("reasoning_run")),
    }
    return write_closed_loop_table(rows, per_case, cfg.get("name") or "closed_loop", cfg.out_dir, extra)
