"""Milliseconds per image of each segmentation metric, i.e. what evaluate.py adds per image beyond inference.

Ground truth: phantom vessel masks; prediction: the mask dilated by one pixel, shifted by two and
with a gap cut into it (so skeletons, components and boundaries all differ). After one warm-up call
each, every metric is timed on the same pairs, interleaved over images, at 512x512 and 256x256; the
median is written. The load average is recorded since other processes may share the cores.

    python benchmarks/bench_eval_metrics.py              # 10 images per size
    python benchmarks/bench_eval_metrics.py --images 30
"""

from __future__ import annotations

import argparse
import csv
import os
import platform
import statistics
from pathlib import Path

import numpy as np
import torch
from _timing import interleaved
from scipy import ndimage

from angionav.data.phantom import PhantomConfig, generate_phantom
from angionav.evaluation import metrics as M

OUT = Path(__file__).resolve().parents[1] / "experiments" / "benchmarks" / "eval_metrics.csv"
METRICS = {"confusion_counts": M.confusion_counts, "cl_dice": M.cl_dice, "betti0_error": M.betti0_error, "hd95": M.hd95}


def perturbed(gt: np.ndarray) -> np.ndarray:
    """A plausible imperfect prediction of ``gt`` (H, W) bool."""
    pred = np.roll(ndimage.binary_dilation(gt), 2, axis=1)
    rows, cols = np.nonzero(pred)
    if len(rows):
        r, c = rows[len(rows) // 2], cols[len(cols) // 2]
        pred[max(r - 3, 0) : r + 3, max(c - 3, 0) : c + 3] = False
    return pred


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--images", type=int, default=10)
    args = parser.parse_args()
    torch.set_num_threads(1)
    load_start = os.getloadavg()[0]
    rows = []
    for size in (512, 256):
        cfg = PhantomConfig(size=size)
        pairs = [
            (perturbed(gt), gt) for gt in (generate_phantom(seed, cfg).mask.astype(bool) for seed in range(args.images))
        ]
        times: dict[str, list[float]] = {name: [] for name in METRICS}
        for fn in METRICS.values():  # warm-up: lazy imports (MONAI) and first-call caches
            fn(*pairs[0])
        for pred, gt in pairs:
            wall, _ = interleaved({name: lambda fn=fn: fn(pred, gt) for name, fn in METRICS.items()}, rounds=1)
            for name, (seconds,) in wall.items():
                times[name].append(1000.0 * seconds)
        for name, values in times.items():
            rows.append(
                {
                    "metric": name,
                    "size": size,
                    "images": len(values),
                    "ms_median": statistics.median(values),
                    "ms_max": max(values),
                }
            )
    OUT.parent.mkdir(parents=True, exist_ok=True)
    with OUT.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=[*rows[0], "cpu", "load_start", "load_end"])
        writer.writeheader()
        for row in rows:
            writer.writerow(
                {
                    **row,
                    "cpu": platform.processor() or platform.machine(),
                    "load_start": load_start,
                    "load_end": os.getloadavg()[0],
                }
            )
    for row in rows:
        print(f"{row['metric']:>16} {row['size']:>4}px  {row['ms_median']:7.2f} ms median  ({row['images']} images)")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
