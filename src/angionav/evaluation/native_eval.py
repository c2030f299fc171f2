"""Segmentation scores of a trained model as a user gets it, at each image's own (native) resolution.

``python -m angionav.evaluation.native_eval <model folder or run> [--split val] [--max-images N] [--out f.json]``

The model is loaded with :class:`~angionav.segmentation.inference.Segmenter` (a shipped ``models/<name>`` folder
holds fp16 weights), every ARCADE image of the split is segmented by ``Segmenter.probs_at_image_size`` (the model
grid of its training; native models see the whole 512 x 512 image) and scored against the native label raster
(the union of the segment polygons at 512 x 512) with ``angionav.evaluation.metrics``: global Dice, per-image
Dice, clDice, Betti-0 error and HD95 (px), as Table I's columns.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from angionav.evaluation import metrics as M


def evaluate_native(
    model,
    root: str | Path,
    split: str = "val",
    max_images: int | None = None,
    tile_size: int | None = None,
    progress: bool = True,
    tta: str = "none",
) -> dict:
    """Scores of ``model`` (a path, or a loaded Segmenter) on ARCADE ``split`` at native resolution; per-image
    lists under ``per_image``."""
    from tqdm import tqdm

    from angionav.data.arcade import list_arcade_names, load_arcade_sample
    from angionav.segmentation.inference import Segmenter

    seg = model if isinstance(model, Segmenter) else Segmenter.from_run(model, "cpu", tile_size=tile_size, tta=tta)
    names = list_arcade_names(root, split)[: max_images or None]
    tp = fp = fn = 0
    per: dict[str, list] = {"name": [], "dice_img": [], "cldice": [], "betti0": [], "hd95": []}
    for name in tqdm(names, disable=not progress, file=sys.stderr):
        sample = load_arcade_sample(root, split, name)
        pred = seg.probs_at_image_size(sample.image) >= seg.threshold
        c = M.confusion_counts(pred, sample.mask)
        tp, fp, fn = tp + c.tp, fp + c.fp, fn + c.fn
        per["name"].append(name)
        per["dice_img"].append(M.dice_from_counts(*c))
        per["cldice"].append(M.cl_dice(pred, sample.mask))
        per["betti0"].append(M.betti0_error(pred, sample.mask))
        per["hd95"].append(M.hd95(pred, sample.mask))
    out = {
        "model": str(getattr(model, "run_id", "") or model),
        "split": split,
        "n_images": len(names),
        "threshold": seg.threshold,
        "tta": seg.tta,
        "model_grid": "native" if seg.input_size is None else seg.input_size,
        "dice": M.dice_from_counts(tp, fp, fn),
        "precision": M.precision_from_counts(tp, fp, fn),
        "recall": M.recall_from_counts(tp, fp, fn),
    }
    for k in ("dice_img", "cldice", "betti0", "hd95"):
        v = np.asarray(per[k], dtype=float)
        out[k], out[f"{k}_std"] = float(v[np.isfinite(v)].mean()), float(v[np.isfinite(v)].std())
    out["per_image"] = per
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m angionav.evaluation.native_eval", description=__doc__.splitlines()[0]
    )
    parser.add_argument("model", help="shipped model folder, run directory or .ckpt")
    parser.add_argument("--root", default="../shared/data/arcade", help="ARCADE folder (holding syntax/)")
    parser.add_argument("--split", default="val")
    parser.add_argument("--max-images", type=int, default=None)
    parser.add_argument("--tile-size", type=int, default=None)
    parser.add_argument("--tta", default="none", help="test-time augmentation: none | flips | dihedral")
    parser.add_argument("--out", default=None, help="write the scores (with per-image lists) as JSON here")
    args = parser.parse_args(argv)
    from angionav.errors import AngionavError

    try:
        scores = evaluate_native(args.model, args.root, args.split, args.max_images, args.tile_size, tta=args.tta)
    except AngionavError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(scores, indent=1))
    print(json.dumps({k: v for k, v in scores.items() if k != "per_image"}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
