"""Milliseconds per phantom image with all its ground truth, on one core, and where the time goes.

In one process, interleaved over seeds: the full ``generate_phantom`` at 512x512 (the dataloader's
cost) and at 256x256, and the four stages of a 512x512 image timed on their own (3D tree + projection,
tube footprints, crossings/bifurcations/routes, background + image finishing). Each stage's share is
its median over the full call's median. The full calls also record process CPU time, which is what
one image costs one core even when other processes share it. The issue's target is under 100 ms per
512x512 image.
The machine's load average is recorded at start and end, since other processes may share the cores.

    python benchmarks/bench_phantom.py               # 20 seeds
    python benchmarks/bench_phantom.py --repeats 100
"""

from __future__ import annotations

import argparse
import csv
import os
import platform
import statistics
from pathlib import Path

import cv2
import numpy as np
import torch
from _timing import timed

from angionav.data.phantom import PhantomConfig, generate_phantom
from angionav.data.phantom.anatomy import sample_heart
from angionav.data.phantom.generate import build_vessels, choose_tree, sample_carm
from angionav.data.phantom.render import background, finish_image, tube_footprint
from angionav.data.phantom.truth import bifurcations, find_crossings, true_routes

OUT = Path(__file__).resolve().parents[1] / "experiments" / "benchmarks" / "phantom_generation.csv"


def _stages(seed: int, cfg: PhantomConfig, times: dict[str, list[float]]) -> None:
    """Run the generator's stages one by one (same calls as generate_phantom) and time each."""
    rng = np.random.default_rng(seed)

    def tree_and_projection():
        tree = choose_tree(rng, cfg)
        heart = sample_heart(rng)
        return build_vessels(heart, tree, rng, cfg, sample_carm(rng, tree, cfg))

    def crossings_routes():
        crossings = find_crossings(vessels, footprints)
        bifurcations(vessels)
        true_routes(vessels, crossings)

    def background_and_noise():
        p = cfg.image_params()
        outline = np.array([[0.3, 0.3], [0.3, 0.7], [0.7, 0.5]]) * cfg.size
        image = background(rng, cfg.size, p["background_texture"], outline)
        finish_image(rng, image, p["blur_sigma_px"], cfg.vignetting, p["noise_poisson"], p["noise_gaussian"], 6)

    stage = timed(tree_and_projection)
    vessels = stage.result
    times.setdefault("stage_tree_and_projection", []).append(stage.wall_ms)
    stage = timed(lambda: [tube_footprint(v.points_rc, v.radius_px, (cfg.size, cfg.size)) for v in vessels])
    footprints = stage.result
    times.setdefault("stage_tube_footprints", []).append(stage.wall_ms)
    times.setdefault("stage_crossings_routes", []).append(timed(crossings_routes).wall_ms)
    times.setdefault("stage_background_and_noise", []).append(timed(background_and_noise).wall_ms)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20, help="seeds per case")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    load_start = os.getloadavg()[0]
    cfg512, cfg256 = PhantomConfig(), PhantomConfig(size=256)
    generate_phantom(0, cfg512)  # warm-up (imports, caches)
    times: dict[str, list[float]] = {}
    cpu: dict[str, list[float]] = {}  # process CPU time: what the call costs one core, whatever the load
    crossings = []
    for seed in range(1, args.repeats + 1):
        for name, cfg in (("generate_512", cfg512), ("generate_256", cfg256)):
            run = timed(generate_phantom, seed, cfg)
            sample = run.result
            times.setdefault(name, []).append(run.wall_ms)
            cpu.setdefault(name, []).append(run.cpu_ms)
            if name == "generate_512":
                crossings.append(len(sample.crossings))
        _stages(seed, cfg512, times)
    load_end = os.getloadavg()[0]
    full = statistics.median(times["generate_512"])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with args.out.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(
            [
                "case",
                "size",
                "repeats",
                "ms_median",
                "ms_mean",
                "ms_max",
                "cpu_ms_median",
                "ratio_to_generate_512",
                "mean_crossings",
                "load_start",
                "load_end",
                "cpu",
            ]
        )
        for name, values in times.items():
            size = 256 if name.endswith("256") else 512
            writer.writerow(
                [
                    name,
                    size,
                    len(values),
                    f"{statistics.median(values):.2f}",
                    f"{statistics.mean(values):.2f}",
                    f"{max(values):.2f}",
                    f"{statistics.median(cpu[name]):.2f}" if name in cpu else "",
                    f"{statistics.median(values) / full:.3f}",
                    f"{np.mean(crossings):.2f}" if name == "generate_512" else "",
                    f"{load_start:.2f}",
                    f"{load_end:.2f}",
                    platform.processor() or platform.machine(),
                ]
            )
    for name, values in times.items():
        cpu_text = f", CPU {statistics.median(cpu[name]):.1f} ms" if name in cpu else ""
        print(
            f"{name:28s} median {statistics.median(values):7.2f} ms  ({statistics.median(values) / full:.2f}x)"
            f"{cpu_text}"
        )
    print(f"load average {load_start:.1f} -> {load_end:.1f}; wrote {args.out}")


if __name__ == "__main__":
    main()
