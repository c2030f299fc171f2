"""Train the tip tracker on rendered frames with exact tip positions, report its error on held-out seeds, ship it.

``python -m angionav.sim.train_tracker [--out models/tip_tracker] [--steps 700] [--train-seeds 64] ...``

Frames: phantom seeds ``TRACKER_TRAIN_SEED_START``.. (never used elsewhere), each with a few random wire states
(random depth, random rotations, so wrong entries too), rendered by ``angionav.sim.frames`` at ``render.size``;
the network trains on ``crop_px`` crops that contain the tip (random position, random flips). Held-out report:
seeds ``TRACKER_HELDOUT_SEED_START``.., full frames and the ROI mode the loop uses (the previous tip a few px
off), error in px against the exact projected tip: median, p95 and the miss rate (error > ``miss_px``).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch

from angionav.sim.config import TRACKER_HELDOUT_SEED_START, TRACKER_TRAIN_SEED_START, RenderConfig, WireConfig
from angionav.sim.frames import FrameRenderer, phantom_config, phantom_roadmap
from angionav.sim.tracker import (
    TipTracker,
    build_net,
    heatmap_target,
    normalise,
    random_wire_state,
    softmax_loss,
)
from angionav.sim.wire import SimTree


def render_examples(
    seeds: range, per_seed: int, render: RenderConfig, seed: int = 0
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """(frames, tips): ``per_seed`` random wire states of each phantom seed, full frames and exact tip (row, col)."""
    rng = np.random.default_rng(seed)
    wire_cfg = WireConfig()
    frames, tips = [], []
    for s in seeds:
        roadmap = phantom_roadmap(int(s), phantom_config(render))
        tree = SimTree.from_sample(roadmap.sample)
        renderer = FrameRenderer(roadmap, render, wire_cfg.radius_mm, seed=int(rng.integers(1 << 31)))
        for _ in range(per_seed):
            wire = random_wire_state(tree, rng)
            tip = wire.tip_rc()
            if not (np.all(tip >= 2) and np.all(tip <= render.size - 3)):
                continue
            frames.append(renderer.render(wire.polyline_3d()))
            tips.append(tip)
    return frames, tips


def crop_batch(frames, tips, idx, crop: int, sigma: float, rng: np.random.Generator):
    xs, ys = [], []
    for i in idx:
        f, t = frames[i], tips[i]
        h = f.shape[0]
        lo = np.clip(np.ceil(t - crop + 4), 0, h - crop).astype(int)
        hi = np.clip(np.floor(t - 4), 0, h - crop).astype(int)
        r0, c0 = (int(rng.integers(lo[k], max(hi[k], lo[k]) + 1)) for k in range(2))
        x = f[r0 : r0 + crop, c0 : c0 + crop]
        rc = t - (r0, c0)
        if rng.random() < 0.5:
            x, rc = x[:, ::-1], np.array([rc[0], crop - 1 - rc[1]])
        if rng.random() < 0.5:
            x, rc = x[::-1], np.array([crop - 1 - rc[0], rc[1]])
        xs.append(normalise(np.ascontiguousarray(x)))
        ys.append(heatmap_target((crop, crop), rc, sigma))
    return torch.from_numpy(np.stack(xs)[:, None]), torch.from_numpy(np.stack(ys)[:, None])


def evaluate(tracker: TipTracker, frames, tips, miss_px: float, prior_jitter_px: float = 3.0, seed: int = 0) -> dict:
    """Error statistics (px) in full-frame mode and in ROI mode (prior = truth + jitter)."""
    rng = np.random.default_rng(seed)
    out = {}
    for mode in ("full", "roi"):
        errors = []
        for f, t in zip(frames, tips):
            tracker.reset()
            prior = t + rng.normal(0, prior_jitter_px, 2) if mode == "roi" else None
            errors.append(float(np.linalg.norm(tracker.track(f, prior).rc - t)))
        e = np.array(errors)
        out[mode] = {
            "frames": len(e),
            "median_px": float(np.median(e)),
            "p95_px": float(np.percentile(e, 95)),
            "mean_px": float(e.mean()),
            "miss_rate": float(np.mean(e > miss_px)),
        }
    return out


def train(
    steps: int = 700,
    train_seeds: int = 64,
    per_seed: int = 14,
    heldout_seeds: int = 20,
    batch: int = 12,
    lr: float = 3e-3,
    crop: int = 64,
    sigma: float = 1.5,
    base_width: int = 8,
    depth: int = 3,
    render: RenderConfig | None = None,
    seed: int = 0,
    miss_px: float = 5.0,
    log=print,
):
    """Train and evaluate; returns (tracker, report dict)."""
    torch.manual_seed(seed)
    render = render or RenderConfig()
    t0 = time.time()
    frames, tips = render_examples(
        range(TRACKER_TRAIN_SEED_START, TRACKER_TRAIN_SEED_START + train_seeds), per_seed, render, seed
    )
    log(f"rendered {len(frames)} training frames in {time.time() - t0:.0f} s")
    net = build_net(base_width, depth)
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps, pct_start=0.1)
    rng = np.random.default_rng(seed)
    net.train()
    t1 = time.time()
    for step in range(steps):
        x, y = crop_batch(frames, tips, rng.integers(len(frames), size=batch), crop, sigma, rng)
        loss = softmax_loss(net(x), y)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        if step % 100 == 0 or step == steps - 1:
            log(f"step {step}: loss {loss.item():.3f} ({time.time() - t1:.0f} s)")
    train_s = time.time() - t1
    config = {
        "model": {"base_width": base_width, "depth": depth},
        "training": {
            "steps": steps,
            "batch": batch,
            "lr": lr,
            "crop_px": crop,
            "sigma_px": sigma,
            "train_seeds": [TRACKER_TRAIN_SEED_START, TRACKER_TRAIN_SEED_START + train_seeds - 1],
            "frames": len(frames),
            "seed": seed,
            "train_s": round(train_s, 1),
            "render": vars(render),
        },
    }
    tracker = TipTracker(net, config=config)
    hf, ht = render_examples(
        range(TRACKER_HELDOUT_SEED_START, TRACKER_HELDOUT_SEED_START + heldout_seeds), 10, render, seed + 1
    )
    report = evaluate(tracker, hf, ht, miss_px)
    report["heldout_seeds"] = [TRACKER_HELDOUT_SEED_START, TRACKER_HELDOUT_SEED_START + heldout_seeds - 1]
    report["miss_px"] = miss_px
    log(json.dumps(report))
    return tracker, report


CARD = """# Tip tracker (closed-loop simulation)

A tiny U-Net (`angionav.segmentation.unet.UNet`, base width {base_width}, depth {depth}, {params} parameters) with a
one-channel keypoint heatmap head, trained from scratch on fluoroscopy frames rendered by `angionav.sim.frames`
from the synthetic phantom (no real images, no downloaded weights). It finds the guidewire tip in a frame.

- **Data and split**: phantom seeds {train_lo}-{train_hi} (tip-tracker training only; disjoint from the phantom's
  training 0.., validation 50000.., Table III 100000.. and closed-loop 300000.. seeds), {frames} frames at
  {size} px (difficulty {difficulty}) with random wire states; held-out report on seeds {held_lo}-{held_hi}.
- **Training**: `{command}`; {steps} steps, batch {batch}, AdamW lr {lr} (one-cycle), spatial-softmax
  cross-entropy against a Gaussian (sigma {sigma} px) at the exact projected tip, {crop} px crops containing the
  tip, random flips, 1 CPU thread, {train_s} s. Commit {commit}; torch {torch}.
- **Held-out error** (px at {size} px, against the exact tip; miss = error > {miss_px} px):
  full frame: median {full_median:.2f}, p95 {full_p95:.2f}, miss rate {full_miss:.1%} ({full_n} frames);
  ROI mode as in the loop ({roi} px window around a prior 3 px off): median {roi_median:.2f}, p95 {roi_p95:.2f},
  miss rate {roi_miss:.1%}.
- **Files**: `model.pt` (fp16 state dict, load with `TipTracker.load`), `config.yaml` (architecture, tracking and
  training settings).
- **Licence**: trained on synthetic data generated by this repository only (no ARCADE images).
- **Limits**: phantom frames only (no real fluoroscopy); one wire appearance (thin line, denser distal coil).
"""


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m angionav.sim.train_tracker", description=__doc__.splitlines()[0])
    p.add_argument("--out", default="models/tip_tracker")
    p.add_argument("--steps", type=int, default=700)
    p.add_argument("--train-seeds", type=int, default=64)
    p.add_argument("--per-seed", type=int, default=14)
    p.add_argument("--heldout-seeds", type=int, default=20)
    p.add_argument("--crop", type=int, default=64)
    p.add_argument("--batch", type=int, default=12)
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    tracker, report = train(
        args.steps, args.train_seeds, args.per_seed, args.heldout_seeds, batch=args.batch, crop=args.crop
    )
    out = Path(args.out)
    tracker.save(out, {"heldout": report})
    from angionav.runs import git_commit

    t, r = tracker.config["training"], tracker.config["training"]["render"]
    card = CARD.format(
        base_width=tracker.config["model"]["base_width"],
        depth=tracker.config["model"]["depth"],
        params=sum(p.numel() for p in tracker.net.parameters()),
        train_lo=t["train_seeds"][0],
        train_hi=t["train_seeds"][1],
        frames=t["frames"],
        size=r["size"],
        difficulty=r["difficulty"],
        held_lo=report["heldout_seeds"][0],
        held_hi=report["heldout_seeds"][1],
        command="python -m angionav.sim.train_tracker " + " ".join(argv if argv is not None else sys.argv[1:]),
        steps=t["steps"],
        batch=t["batch"],
        lr=t["lr"],
        sigma=t["sigma_px"],
        crop=t["crop_px"],
        train_s=t["train_s"],
        commit=git_commit(),  # the code that trained it, wherever the working directory is
        torch=torch.__version__,
        miss_px=report["miss_px"],
        full_median=report["full"]["median_px"],
        full_p95=report["full"]["p95_px"],
        full_miss=report["full"]["miss_rate"],
        full_n=report["full"]["frames"],
        roi=tracker.roi_px,
        roi_median=report["roi"]["median_px"],
        roi_p95=report["roi"]["p95_px"],
        roi_miss=report["roi"]["miss_rate"],
    )
    (out / "README.md").write_text(card)
    print(f"wrote {out}/model.pt, config.yaml, README.md ({platform.python_version()})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
