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
import time
from pathlib import Path

import cv2
import numpy as np
import torch

from angionav.data.phantom import PhantomConfig, generate_phantom
from angionav.data.phantom.anatomy import sample_heart
from angionav.data.phantom.generate import build_vessels, choose_tree, sample_carm
from angionav.data.phantom.render import background, finish_image, tube_footprint
from angionav.data.phantom.truth import bifurcations, find_crossings, true_routes

OUT = Path(__file__).resolve().parents[1] / "experiments" / "benchmarks" / "phantom_generation.csv"


def _stages(seed: int, cfg: PhantomConfig, times: dict[str, list[float]]) -> None:
    """Run the generator's stages one by one (same calls as generate_phantom) and time each."""
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    tree = choose_tree(rng, cfg)
    heart = sample_heart(rng)
    carm = sample_carm(rng, tree, cfg)
    vessels = build_vessels(heart, tree, rng, cfg, carm)
    t1 = time.perf_counter()
    footprints = [tube_footprint(v.points_rc, v.radius_px, (cfg.size, cfg.size)) for v in vessels]
    t2 = time.perf_counter()
    crossings = find_crossings(vessels, footprints)
    bifurcations(vessels)
    true_routes(vessels, crossings)
    t3 = time.perf_counter()
    p = cfg.image_params()
    outline = np.array([[0.3, 0.3], [0.3, 0.7], [0.7, 0.5]]) * cfg.size
    image = background(rng, cfg.size, p["background_texture"], outline)
    finish_image(rng, image, p["blur_sigma_px"], cfg.vignetting, p["noise_poisson"], p["noise_gaussian"], 6)
    t4 = time.perf_counter()
    for name, dt in (("stage_tree_and_projection", t1 - t0), ("stage_tube_footprints", t2 - t1),
                     ("stage_crossings_routes", t3 - t2), ("stage_background_and_noise", t4 - t3)):
        times.setdefault(name, []).append(dt * 1e3)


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
            t, c = time.perf_counter(), time.process_time()
            sample = generate_phantom(seed, cfg)
            times.setdefault(name, []).append((time.perf_counter() - t) * 1e3)
            cpu.setdefault(name, []).append((time.process_time() - c) * 1e3)
            if name == "generate_512":
                crossings.append(len(sample.crossings))
        _stages(seed, cfg512, times)
    load_end = os.getloadavg()[0]
    full = statistics.median(times["generate_512"])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with args.out.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["case", "size", "repeats", "ms_median", "ms_mean", "ms_max", "cpu_ms_median",
                         "ratio_to_generate_512",
                         "mean_crossings", "load_start", "load_end", "cpu"])
        for name, values in times.items():
            size = 256 if name.endswith("256") else 512
            writer.writerow([name, size, len(values), f"{statistics.median(values):.2f}",
                             f"{statistics.mean(values):.2f}", f"{max(values):.2f}",
                             f"{statistics.median(cpu[name]):.2f}" if name in cpu else "",
                             f"{statistics.median(values) / full:.3f}",
                             f"{np.mean(crossings):.2f}" if name == "generate_512" else "",
                             f"{load_start:.2f}", f"{load_end:.2f}", platform.processor() or platform.machine()])
    for name, values in times.items():
        cpu_text = f", CPU {statistics.median(cpu[name]):.1f} ms" if name in cpu else ""
        print(f"{name:28s} median {statistics.median(values):7.2f} ms  ({statistics.median(values) / full:.2f}x)"
              f"{cpu_text}")
    print(f"load average {load_start:.1f} -> {load_end:.1f}; wrote {args.out}")


if __name__ == "__main__":
    main()
