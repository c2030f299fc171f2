"""Ship a trained segmentation run as ``models/<name>/`` (``angionav.runs.export_run``) with its model card facts.

    python -m angionav.evaluation.ship_models <run dir> models/<name> [--native-json f.json] [--command "..."] [--onnx]

Besides ``model.pt``, ``config.yaml`` and ``README.md`` (written by ``export_run``), ``metrics.json`` holds the
numbers of the card: ``val_check``, the per-image Dice of the first ``--check-images`` validation images computed
from the exported fp16 weights by :func:`val_check` (``tests/test_shipped_models.py`` recomputes them), and, when
``--native-json`` is given, the native-resolution scores of the whole val split (``native_eval``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ARCADE_ATTRIBUTION = "ARCADE dataset, Popov et al. 2023, CC BY 4.0 (https://creativecommons.org/licenses/by/4.0/)"


def val_check(model: str | Path, n_images: int = 4, data_root: str | Path | None = None) -> dict:
    """Per-image Dice of the model (as shipped) on the first ``n_images`` validation items of its own data config
    (ARCADE: whole native images against the native label raster; phantom: the run's validation seeds)."""
    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    from angionav.evaluation import metrics as M
    from angionav.runs import load_config
    from angionav.segmentation.inference import Segmenter

    cfg = load_config(model)
    data = OmegaConf.to_container(cfg.data, resolve=True)
    data["max_images"] = {**dict(data.get("max_images") or {}), "val": n_images}
    if data_root is not None:
        data["root"] = str(data_root)
    dataset = instantiate(OmegaConf.create(data)).dataset("val")
    seg = Segmenter.from_run(model, "cpu")
    names, dice = [], []
    for i in range(min(n_images, len(dataset))):
        item = dataset[i]
        image, mask = item["image"][0].numpy(), item["mask"][0].numpy() > 0.5
        pred = seg.probs_at_image_size(image) >= seg.threshold
        names.append(item["name"])
        dice.append(float(M.dice(pred, mask)))
    return {"n_images": len(names), "names": names, "dice_img": dice, "mean_dice_img": float(np.mean(dice))}


def card_section(native: dict | None, check: dict, source: str, notes: str = "") -> str:
    """Markdown for the card: native-resolution val scores, the val check, the data licence."""
    lines = []
    if native:
        lines += [
            "## Validation at native resolution (all images of the split)",
            "",
            f"Scored by `python -m angionav.evaluation.native_eval` on ARCADE `{native['split']}` "
            f"({native['n_images']} images, 512 x 512, against the native label raster; threshold "
            f"{native['threshold']}):",
            "",
            "| metric | value |",
            "|---|---|",
            f"| per-image Dice | {native['dice_img']:.4f} +- {native['dice_img_std']:.4f} |",
            f"| per-image clDice | {native['cldice']:.4f} +- {native['cldice_std']:.4f} |",
            f"| global Dice | {native['dice']:.4f} |",
            f"| precision / recall (global) | {native['precision']:.4f} / {native['recall']:.4f} |",
            f"| Betti-0 error (per image) | {native['betti0']:.2f} |",
            f"| HD95 (px, per image) | {native['hd95']:.2f} |",
            "",
        ]
    lines += [
        "## Check",
        "",
        f"Per-image Dice of the shipped fp16 weights on the first {check['n_images']} val "
        f"images ({', '.join(check['names'])}): "
        + ", ".join(f"{d:.4f}" for d in check["dice_img"])
        + " (`metrics.json`, recomputed by `tests/test_shipped_models.py`).",
        "",
    ]
    if notes:
        lines += ["## Notes", "", notes, ""]
    if source.startswith("arcade"):
        lines += [
            "## Licence",
            "",
            f"Trained on the {ARCADE_ATTRIBUTION}. Attribute ARCADE when you use or redistribute these weights.",
            "",
        ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m angionav.evaluation.ship_models", description=__doc__.splitlines()[0]
    )
    parser.add_argument("run")
    parser.add_argument("out")
    parser.add_argument("--native-json", default=None)
    parser.add_argument("--command", default=None)
    parser.add_argument("--notes", default="")
    parser.add_argument("--check-images", type=int, default=4)
    parser.add_argument("--onnx", action="store_true", help="also write model.onnx (plan.py runtime=onnxruntime)")
    args = parser.parse_args(argv)
    from omegaconf import OmegaConf

    from angionav.runs import export_run, load_config

    out = export_run(args.run, args.out, command=args.command, onnx=args.onnx)
    cfg = OmegaConf.load(out / "config.yaml")
    if cfg.get("ckpt_path") not in (None, "last"):  # a warm start's checkpoint path is this machine's, not the model's
        cfg.ckpt_path = "warm start (see the card)"
        OmegaConf.save(cfg, out / "config.yaml")
    source = str(load_config(out).data.source)
    check = val_check(out, args.check_images)
    native = json.loads(Path(args.native_json).read_text()) if args.native_json else None
    if native:
        native = {k: v for k, v in native.items() if k != "per_image"}
    (out / "metrics.json").write_text(json.dumps({"val_check": check, "val_native": native}, indent=1))
    with open(out / "README.md", "a") as fh:
        fh.write("\n" + card_section(native, check, source, args.notes))
    print(f"shipped {out}: {(out / 'model.pt').stat().st_size / 2**20:.2f} MB, val check {check['mean_dice_img']:.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
