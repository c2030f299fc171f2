"""Inference throughput of SCAR-UNet relative to the plain U-Net of the same width, side by side.

Both networks (and optionally the one-component-off ablations) are built in one process and timed in
interleaved rounds (the order alternates every round) after a warm-up forward, batch 1, no grad, eval
mode. The warm-up runs under torch's FLOP counter, so the CSV also gives each model's FLOPs. The machine's
load average is recorded at the start and end, since other processes may share the cores. FPS ratios
to U-Net are given three ways: from median times, from minimum times (least disturbed by other load),
as the median of per-round ratios of back-to-back forwards, and from the process CPU time (what the
forward itself used, not time spent waiting for a core; with one thread the most load-robust of the four).
``flop_ratio`` counts only conv / matmul FLOPs (torch's FLOP counter), i.e. the compute-bound limit.

The paper reports 58 FPS for SCAR-UNet and 68 FPS for U-Net on a GPU at 512x512: a ratio of 0.85.

    python benchmarks/bench_scarunet.py                      # 512x512, base 64, depth 4, 3 rounds
    python benchmarks/bench_scarunet.py --size 256 --base-width 16 --ablations --rounds 5
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
from pathlib import Path

import torch
from _timing import interleaved, write_rows
from torch.utils.flop_counter import FlopCounterMode

from angionav.segmentation.scarunet import SCARUNet
from angionav.segmentation.unet import UNet

OUT = Path(__file__).resolve().parents[1] / "experiments" / "benchmarks" / "scarunet_vs_unet.csv"
ABLATIONS = {
    "scarunet_no_coordatt": {"use_coordatt": False},
    "scarunet_no_simam": {"use_simam": False},
    "scarunet_no_se": {"use_se": False},
    "scarunet_no_aspp": {"use_aspp": False},
}


def build_models(base_width: int, depth: int, ablations: bool) -> dict[str, torch.nn.Module]:
    """U-Net and SCAR-UNet (full; aux head on, as trained) of the same width, plus optional ablations."""
    models: dict[str, torch.nn.Module] = {
        "unet": UNet(base_width=base_width, depth=depth),
        "scarunet": SCARUNet(base_width=base_width, depth=depth),
    }
    if ablations:
        models.update({k: SCARUNet(base_width=base_width, depth=depth, **v) for k, v in ABLATIONS.items()})
    return {name: m.eval() for name, m in models.items()}


def time_models(models: dict[str, torch.nn.Module], x: torch.Tensor, rounds: int) -> tuple[dict, dict, dict]:
    """Wall and process-CPU seconds per forward for each model and round (interleaved), and FLOPs per forward."""
    flops = {}
    with torch.inference_mode():
        for name, model in models.items():
            with FlopCounterMode(display=False) as counter:
                model(x)  # warm-up
            flops[name] = counter.get_total_flops()
        times, cpu_times = interleaved({name: lambda m=m: m(x) for name, m in models.items()}, rounds, alternate=True)
    return times, cpu_times, flops


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--size", type=int, default=512, help="square input side in pixels")
    parser.add_argument("--base-width", type=int, default=64)
    parser.add_argument("--depth", type=int, default=4)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    parser.add_argument("--ablations", action="store_true", help="also time the one-component-off variants")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()

    torch.manual_seed(0)
    torch.set_num_threads(args.threads)
    models = build_models(args.base_width, args.depth, args.ablations)
    x = torch.rand(1, 1, args.size, args.size)
    load_start = os.getloadavg()
    times, cpu_times, flops = time_models(models, x, args.rounds)
    load_end = os.getloadavg()

    ref, cpu_ref = times["unet"], statistics.median(cpu_times["unet"])
    rows = []
    for name, ts in times.items():
        median, cpu_median = statistics.median(ts), statistics.median(cpu_times[name])
        # the ratio of two forwards timed back to back is less exposed to load drifting over the run
        paired = statistics.median(r / t for r, t in zip(ref, ts))
        rows.append({
            "model": name,
            "size": args.size,
            "batch": 1,
            "base_width": args.base_width,
            "depth": args.depth,
            "device": "cpu",
            "threads": args.threads,
            "params_m": round(sum(p.numel() for p in models[name].parameters()) / 1e6, 3),
            "gflops": round(flops[name] / 1e9, 2),
            "rounds": args.rounds,
            "median_s": round(median, 4),
            "min_s": round(min(ts), 4),
            "fps": round(1 / median, 3),
            "fps_ratio_median": round(statistics.median(ref) / median, 3),
            "fps_ratio_min": round(min(ref) / min(ts), 3),
            "fps_ratio_paired": round(paired, 3),
            "cpu_median_s": round(cpu_median, 4),
            "cpu_time_ratio": round(cpu_ref / cpu_median, 3),
            "flop_ratio": round(flops["unet"] / flops[name], 3),
            "round_times_s": ";".join(f"{t:.4f}" for t in ts),
            "loadavg_1m_start": round(load_start[0], 2),
            "loadavg_1m_end": round(load_end[0], 2),
            "cpu_count": os.cpu_count(),
            "torch": torch.__version__,
            "machine": platform.machine(),
        })  # fmt: skip
    write_rows(rows, args.out)
    for row in rows:
        print(
            f"{row['model']:22s} median {row['median_s']:.3f} s  min {row['min_s']:.3f} s  FPS ratio to U-Net: "
            f"median {row['fps_ratio_median']:.3f}  min {row['fps_ratio_min']:.3f}  paired {row['fps_ratio_paired']:.3f}"
            f"  CPU-time {row['cpu_time_ratio']:.3f}  (FLOP ratio {row['flop_ratio']:.3f})"
        )
    print(f"load average {load_start[0]:.2f} -> {load_end[0]:.2f}; wrote {args.out}")


if __name__ == "__main__":
    main()
