"""Per-frame cost of the closed loop on 256 px frames: is tracking + control real-time on a CPU?

One closed-loop run per case (ground-truth route, shipped tip tracker, 1 thread) on held-out phantom seeds
(``CLOSED_LOOP_SEED_START``..); every frame is timed stage by stage with ``time.perf_counter``:
rendering (the simulator, not part of a robot), tip tracking in the ROI the loop uses, tip tracking on the full
frame (the fallback, timed on the same frames), and the controller's step. Each stage is timed twice: CPU
time of this thread (``time.thread_time``: the work one core does, which is what real time on a CPU needs) and
wall time (``time.perf_counter``: on a shared, oversubscribed machine many times the CPU time, because the
process waits for a core). The CSV gives median and p95 per stage and clock, the frame period at ``--fps`` and
the ratios to it: (tracking + control) / frame period below 1 is real time.

    python benchmarks/bench_closed_loop.py [--cases 3] [--fps 15] [--out experiments/benchmarks/closed_loop.csv]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import numpy as np
import torch
from _timing import write_rows

from angionav.evaluation.closed_loop import closed_loop_cases, true_junction_branches
from angionav.sim.config import CLOSED_LOOP_SEED_START, ControllerConfig, RenderConfig, WireConfig
from angionav.sim.controller import Controller
from angionav.sim.frames import FrameRenderer, phantom_config, phantom_roadmap
from angionav.sim.tracker import TipTracker
from angionav.sim.wire import Guidewire, SimTree

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cases", type=int, default=3)
    parser.add_argument("--fps", type=float, default=15.0)
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--max-frames", type=int, default=150, help="frames per case at most")
    parser.add_argument("--tracker", default=str(REPO / "models" / "tip_tracker"))
    parser.add_argument("--out", default=str(REPO / "experiments" / "benchmarks" / "closed_loop.csv"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    render = RenderConfig(frame_rate_hz=args.fps, size=args.size)
    wire_cfg, ctrl_cfg = WireConfig(), ControllerConfig()
    tracker = TipTracker.load(args.tracker)
    stages = ("render", "track_roi", "track_full", "control")
    times: dict[str, dict[str, list[float]]] = {"cpu": {k: [] for k in stages}, "wall": {k: [] for k in stages}}

    def timed(clock_log, stage, fn):
        w0, c0 = time.perf_counter(), time.thread_time()
        out = fn()
        clock_log["cpu"][stage].append(time.thread_time() - c0)
        clock_log["wall"][stage].append(time.perf_counter() - w0)
        return out

    for case in closed_loop_cases(args.cases, CLOSED_LOOP_SEED_START, render):
        roadmap = phantom_roadmap(case.seed, phantom_config(render))
        tree = SimTree.from_sample(roadmap.sample)
        wire = Guidewire.create(tree, wire_cfg, seed=case.seed, root=case.chain[0])
        junction_rcs, junction_others = true_junction_branches(roadmap.sample, case)
        ctrl = Controller.create(
            case.true_route_rc,
            junction_rcs,
            case.target_rc,
            ctrl_cfg,
            args.fps,
            wire_cfg.bend_deg,
            start_rc=wire.tip_rc(),
            junction_others=junction_others,
        )
        renderer = FrameRenderer(roadmap, render, wire_cfg.radius_mm, seed=case.seed)
        tracker.reset()
        prior = wire.tip_rc()
        for k in range(args.max_frames):
            frame = timed(times, "render", lambda: renderer.render(wire.polyline_3d()))
            track = timed(times, "track_roi", lambda: tracker.track(frame, prior if k == 0 else None))
            cmd = timed(times, "control", lambda: ctrl.step(track.rc))
            # the full-frame fallback on the same frame (its result is not used)
            timed(times, "track_full", lambda: tracker.detect(frame))
            if cmd.state in ("arrived", "stalled", "gave_up"):
                break
            wire.rotate(cmd.rotate_deg)
            wire.advance(cmd.advance_mm)
    period_ms = 1000.0 / args.fps
    rows = []
    for clock, log in times.items():
        ms = {k: 1000.0 * np.asarray(v) for k, v in log.items()}
        ms["tracking_roi+control"] = ms["track_roi"] + ms["control"]
        ms["tracking_full+control"] = ms["track_full"] + ms["control"]
        rows += [
            {"stage": k, "clock": clock, "median_ms": float(np.median(v)), "p95_ms": float(np.percentile(v, 95))}
            for k, v in ms.items()
        ]
    n_frames = len(times["cpu"]["control"])
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    for r in rows:
        r.update(
            {
                "frame_period_ms": period_ms,
                "ratio_median_to_period": r["median_ms"] / period_ms,
                "ratio_p95_to_period": r["p95_ms"] / period_ms,
                "frames": n_frames,
                "size_px": args.size,
                "fps": args.fps,
                "threads": 1,
                "load_avg_1min": round(load, 2),
                "cpu": platform.processor() or platform.machine(),
                "torch": torch.__version__,
            }
        )
    out = write_rows(rows, args.out)
    for r in rows:
        print(
            f"{r['stage']:>22} ({r['clock']:>4}): median {r['median_ms']:6.2f} ms, p95 {r['p95_ms']:6.2f} ms, "
            f"{r['ratio_median_to_period']:.3f} / {r['ratio_p95_to_period']:.3f} of the {period_ms:.1f} ms period"
        )
    print(f"wrote {out} ({n_frames} frames, load average {load:.1f})")


if __name__ == "__main__":
    main()
