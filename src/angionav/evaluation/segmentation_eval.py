"""Tables I, II and the loss-weight sweep: evaluate segmentation runs on one split and tabulate them.

Overlap scores (``dice``, ``precision``, ``recall``) are global (micro) over every pixel of the
split, exactly the ``val/dice`` that training logs; ``dice_img`` is the per-image mean. Topology
and boundary scores (``cldice``, ``betti0``, ``hd95`` in pixels of the evaluated image size) are
per-image means. FPS of all runs is measured afterwards, together, by :func:`compare_fps`.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf
from torch.utils.data import DataLoader

import angionav
from angionav.evaluation import metrics as M
from angionav.evaluation.speed import compare_fps, resolve_device
from angionav.evaluation.tables import (
    aggregate_seeds,
    describe_constants,
    describe_provenance,
    format_mean_std,
    write_table,
)
from angionav.runs import find_runs, git_commit, open_run, read_overrides

log = logging.getLogger(__name__)

METRICS = ("dice", "precision", "recall", "dice_img", "cldice", "betti0", "hd95")
SPEED = ("fps", "ms", "fps_ratio")
MODEL_LABELS = {
    "unet": "U-Net",
    "attention_unet": "Attention U-Net",
    "deeplabv3plus": "DeepLabv3+",
    "transunet": "TransUNet",
    "swinunet": "Swin-UNet",
    "scarunet": "SCAR-UNet",
}
ABLATION_LABELS = {
    "coordatt": "CoordAttention",
    "simam": "SimAM",
    "se": "SE",
    "aspp": "ASPP",
    "hybrid_loss": "Hybrid Loss (Dice only)",
    "aux": "auxiliary head",
}
HEADERS = {
    "dice": "Dice (%)",
    "precision": "Precision (%)",
    "recall": "Recall (%)",
    "cldice": "clDice (%)",
    "betti0": "Betti-0 error",
    "hd95": "HD95 (px)",
    "fps": "FPS",
    "fps_ratio": "FPS / U-Net",
}
SPLITS = {"val": ("validate", "val_dataloader"), "test": ("test", "test_dataloader")}


def split_loader(
    cfg: DictConfig, split: str, data_override: Mapping[str, Any] | None = None
) -> tuple[DataLoader, str, DictConfig]:
    """The run's datamodule (``cfg.data`` with ``data_override`` merged in) and its loader for ``split``.

    Returns (loader, split actually read, the data config used): a datamodule's ``test`` may be
    another split (ARCADE's is val).
    """
    if split not in SPLITS:
        raise ValueError(f"split must be one of {sorted(SPLITS)}, got '{split}' (train batches are augmented)")
    data_cfg = OmegaConf.merge(cfg.data, OmegaConf.create(dict(data_override or {})))
    datamodule = instantiate(data_cfg)
    stage, loader_name = SPLITS[split]
    datamodule.setup(stage)
    actual = getattr(datamodule, "test_split", split) if split == "test" else split
    return getattr(datamodule, loader_name)(), actual, data_cfg


@torch.no_grad()
def evaluate_module(
    module: torch.nn.Module, loader: DataLoader, max_images: int | None = None, device: str | torch.device = "cpu"
) -> dict[str, float]:
    """Scores of ``module.predict_probs(image) > module.threshold`` against every mask of ``loader``.

    Returns ``dice``, ``precision``, ``recall`` (global), ``dice_img``, ``cldice``, ``betti0``, ``hd95``
    (per-image means, HD95 in pixels), ``n_images`` and the images' ``height`` and ``width``.

    The strict ``>`` is torchmetrics' binarisation, so ``dice`` reproduces the logged ``val/dice``.
    """
    threshold = float(getattr(module, "threshold", 0.5))
    module.to(device).eval()
    tp = fp = fn = 0
    per_image: dict[str, list[float]] = {k: [] for k in ("dice_img", "cldice", "betti0", "hd95")}
    for batch in loader:
        images, masks = batch["image"], batch["mask"]
        if max_images is not None:
            remaining = max_images - len(per_image["dice_img"])
            images, masks = images[:remaining], masks[:remaining]
        preds = (module.predict_probs(images.to(device)) > threshold).cpu().numpy()[:, 0]
        truths = masks.numpy()[:, 0] > 0.5
        for pred, gt in zip(preds, truths):
            counts = M.confusion_counts(pred, gt)
            tp, fp, fn = tp + counts.tp, fp + counts.fp, fn + counts.fn
            per_image["dice_img"].append(M.dice_from_counts(*counts))
            per_image["cldice"].append(M.cl_dice(pred, gt))
            per_image["betti0"].append(M.betti0_error(pred, gt))
            per_image["hd95"].append(M.hd95(pred, gt))
        if max_images is not None and len(per_image["dice_img"]) >= max_images:
            break
    if not per_image["dice_img"]:
        raise ValueError("the split has no images to evaluate")
    return {
        "dice": M.dice_from_counts(tp, fp, fn),
        "precision": M.precision_from_counts(tp, fp, fn),
        "recall": M.recall_from_counts(tp, fp, fn),
        "n_images": len(per_image["dice_img"]),
        **{k: float(np.mean(v)) for k, v in per_image.items()},
        "height": int(images.shape[-2]),
        "width": int(images.shape[-1]),
    }


def _ablation_text(cfg: DictConfig) -> str:
    return ",".join(sorted(k for k, v in (cfg.get("ablations") or {}).items() if v is False))


SWEEP_GROUPS = ("loss", "optimizer", "scheduler", "scale")


def _sweep_params(cfg: DictConfig) -> dict[str, Any]:
    """The resolved settings a sweep may vary: model, ablations, seed-free trainer budget and every scalar of
    ``SWEEP_GROUPS`` (``loss.w2``, ``optimizer.lr``, ...), whether set on the command line or by interpolation."""
    params: dict[str, Any] = {
        "model": cfg.get("model_name", ""),
        "ablations": _ablation_text(cfg),
        "trainer.max_steps": OmegaConf.select(cfg, "trainer.max_steps"),
    }
    for group in SWEEP_GROUPS:
        node = cfg.get(group)
        if node is None:
            continue
        for key, value in OmegaConf.to_container(node, resolve=True).items():
            if not isinstance(value, (dict, list)) and not str(key).startswith("_"):
                params[f"{group}.{key}"] = value
    return params


class _ProbsOnly(torch.nn.Module):
    """Times the inference step a user runs: the net and the sigmoid of its main output."""

    def __init__(self, module: torch.nn.Module) -> None:
        super().__init__()
        self.module = module

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.module.predict_probs(images)


def evaluate_segmentation(
    run_dirs: str | Path | Sequence[str | Path],
    split: str = "val",
    data_override: Mapping[str, Any] | None = None,
    fps: bool = True,
    max_images: int | None = None,
    device: str = "cpu",
    checkpoint: str = "best",
    fps_warmup: int = 3,
    fps_repeats: int = 10,
    fps_rounds: int = 3,
    reference: str = "unet",
) -> list[dict[str, Any]]:
    """One row per run: identity, data, the scores of :func:`evaluate_module` and (``fps``) its speed.

    ``run_dirs`` goes through :func:`find_runs` (dirs, globs, sweeps). FPS is measured once per
    ``run_name`` (seeds share an architecture), all in one process, at batch 1 and the first run's
    image size, with ``fps_ratio`` relative to the run named ``reference``.
    """
    torch_device = resolve_device(device)
    commit = git_commit(Path(angionav.__file__).resolve().parent)  # the evaluating code, wherever cwd is
    rows, nets = [], {}
    image_size = None
    for run_dir in find_runs(run_dirs):
        run = open_run(run_dir, kind="segmentation", checkpoint=checkpoint)
        cfg, module = run.config, run.module()
        loader, actual_split, data_cfg = split_loader(cfg, split, data_override)
        scores = evaluate_module(module, loader, max_images, torch_device)
        size = (scores["height"], scores["width"])
        image_size = image_size or size
        if size != image_size:
            log.warning(
                "%s is evaluated at %s px but FPS is measured at %s px for every model", run_dir, size, image_size
            )
        step = run.step()
        overrides = read_overrides(run_dir)
        train_commit = run.commit  # the training code's commit, when train.py recorded it
        rows.append(
            {
                "run_name": cfg.get("run_name", Path(run_dir).name),
                "model_name": cfg.get("model_name", ""),
                "seed": cfg.get("seed"),
                "ablations": _ablation_text(cfg),
                "dataset": data_cfg.get("source", data_cfg.get("_target_", "")),
                "split": actual_split,
                **scores,
                "checkpoint": checkpoint,
                "step": step,
                "commit": commit,
                "train_commit": train_commit,
                "run_dir": str(run_dir),
                "segmentation_run": run.id,
                "config_hash": run.config_hash,
                "overrides": " ".join(f"{k}={v}" for k, v in overrides.items()),
                "_params": _sweep_params(cfg),
            }
        )
        nets.setdefault(rows[-1]["run_name"], module)
    if fps:
        timed = {name: _ProbsOnly(m) for name, m in nets.items()}
        speed = compare_fps(timed, (1, 1, *image_size), fps_warmup, fps_repeats, fps_rounds, torch_device, reference)
        for row in rows:
            s = speed[row["run_name"]]
            row.update(
                fps=s["fps"],
                ms=s["ms"],
                fps_ratio=s["ratio"],
                device=s["device_name"],
                fps_input="1x1x{}x{}".format(*image_size),
            )
    return rows


def method_label(row: Mapping[str, Any], ablation_table: bool = False) -> str:
    """``U-Net``, ``SCAR-UNet w/o SimAM + SE``; in an ablation table ``w/o SimAM + SE`` and ``Full SCAR-UNet``."""
    base = MODEL_LABELS.get(row.get("model_name") or "", row.get("model_name") or row["run_name"])
    off = " + ".join(ABLATION_LABELS.get(a, a) for a in filter(None, str(row.get("ablations", "")).split(",")))
    if not off:
        return f"Full {base}" if ablation_table else base
    return f"w/o {off}" if ablation_table else f"{base} w/o {off}"


def _paper_order(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Table I's order (U-Net ... SCAR-UNet), each model before its ablations, ablations in Table II's order
    (CoordAttention, SimAM, SE, ASPP, loss); anything unknown after the known, as given (the sort is stable)."""
    models = {name: i for i, name in enumerate(MODEL_LABELS)}
    parts = {name: i for i, name in enumerate(ABLATION_LABELS)}

    def key(row: Mapping[str, Any]) -> tuple:
        off = [parts.get(a, len(parts)) for a in filter(None, str(row.get("ablations", "")).split(","))]
        return models.get(row.get("model_name"), len(models)), len(off) > 0, sorted(off)

    return sorted(rows, key=key)


def _formatters(columns: Sequence[str]) -> dict:
    percent = {"dice", "precision", "recall", "cldice"}
    out = {}
    for c in columns:
        if c in percent:
            out[c] = lambda r, c=c: format_mean_std(r[c], r.get(f"{c}_std"), scale=100, digits=1)
        elif c in ("betti0", "hd95"):
            out[c] = lambda r, c=c: format_mean_std(r[c], r.get(f"{c}_std"), digits=2)
        elif c == "fps":  # seeds share one timing per architecture: no spread to show
            out[c] = lambda r: format_mean_std(r["fps"], None, digits=0)
        elif c == "fps_ratio":
            out[c] = lambda r: "–" if np.isnan(r["fps_ratio"]) else f"{r['fps_ratio']:.2f}×"
    return out


def _caption(title: str, rows: Sequence[Mapping[str, Any]]) -> str:
    facts = describe_constants(
        rows,
        {
            "dataset": "Dataset",
            "split": "split",
            "n_images": "images",
            "device": "FPS device",
            "fps_input": "FPS input",
        },
    )
    facts = f"{facts} {describe_provenance(rows)}".strip()
    return (
        f"{title}. Dice, Precision, Recall: global over all pixels (threshold 0.5); clDice, Betti-0 error "
        f"(8-connected components) and HD95 (pixels): per-image means; mean ± std over seeds; FPS at batch 1 "
        f"after warm-up, all models in one process. {facts}"
    ).strip()


def write_segmentation_table(
    rows: Sequence[Mapping[str, Any]],
    table: str = "table1",
    out_dir: str | Path = "experiments/results",
    name: str | None = None,
) -> tuple[Path, Path]:
    """Write Table I (models), Table II (ablations) or the sweep table; returns (csv_path, tex_path).

    table1/table2 aggregate seeds of the same ``run_name`` (mean ± std); table2 lists ablations
    first and the full model last. ``sweep`` keeps one row per run, with the resolved settings that differ
    between runs (``_sweep_params``: loss weights, optimizer, model, ...) as leading columns.
    """
    speed = [c for c in SPEED if all(c in r for r in rows)]
    # The ratio column only when the reference (U-Net) was among the timed runs.
    timed = [c for c in ("fps", "fps_ratio") if c in speed and not all(np.isnan(r[c]) for r in rows)]
    shown = ["dice", "precision", "recall", "cldice", "betti0", "hd95", *timed]
    clean = [{k: v for k, v in r.items() if k != "_params"} for r in rows]
    if table in ("table1", "table2"):
        agg = _paper_order(aggregate_seeds(clean, metrics=[*METRICS, *speed]))
        if table == "table2":  # as in the paper: each ablation, then the full model
            agg = [r for r in agg if r["ablations"]] + [r for r in agg if not r["ablations"]]
        agg = [{"method": method_label(r, ablation_table=table == "table2"), **r} for r in agg]
        title = "Vessel segmentation" if table == "table1" else "Ablation study of SCAR-UNet"
        headers = {"method": "Method" if table == "table1" else "Model Variant", **HEADERS}
        return write_table(
            agg,
            name or table,
            out_dir,
            columns=["method", *shown],
            headers=headers,
            caption=_caption(title, agg),
            formatters=_formatters(shown),
        )
    if table == "sweep":
        keys = list(dict.fromkeys(k for r in rows for k in r.get("_params", {})))
        swept = [k for k in keys if len({str(r.get("_params", {}).get(k)) for r in rows}) > 1]
        out = [
            {"run_name": c["run_name"], **{k: r.get("_params", {}).get(k, "") for k in swept}, **c}
            for r, c in zip(rows, clean)
        ]

        def by_value(row: Mapping[str, Any]) -> tuple:  # numbers by value, then text, swept column by column
            return tuple(
                (0, float(row[k]), "") if isinstance(row[k], (int, float)) else (1, 0.0, str(row[k])) for k in swept
            )

        out.sort(key=by_value)
        return write_table(
            out,
            name or table,
            out_dir,
            columns=["run_name", *swept, "seed", *shown],
            headers={"run_name": "Run", "seed": "Seed", **HEADERS},
            caption=_caption("Loss-weight sweep", out),
            formatters=_formatters(shown),
        )
    raise ValueError(f"unknown segmentation table '{table}': choose table1, table2 or sweep")
