"""Segmentation scores of a trained model as a user gets it, at each image's own (native) resolution.

``python -m angionav.evaluation.native_eval <model folder or run> [--split val] [--max-images N] [--out f.json]``
``python -m angionav.evaluation.native_eval <model> --dataset cimat --root ../shared/data/cimat_angios80 --split test``

The model is loaded with :class:`~angionav.segmentation.inference.Segmenter` (a shipped ``models/<name>`` folder
holds fp16 weights), every ARCADE image of the split is segmented by ``Segmenter.probs_at_image_size`` (the model
grid of its training; native models see the whole 512 x 512 image) and scored against the native label raster
(the union of the segment polygons at 512 x 512) with ``angionav.evaluation.metrics``: global Dice, per-image
Dice, clDice, Betti-0 error and HD95 (px), as Table I's columns. ``dataset="cimat"`` scores the CIMAT/IMSS
angiograms instead (300 x 300, whole-tree masks; another hospital's images, none trained or tuned on): a check of
how a model carries over to data it has never seen, whose labels also mark the small branches ARCADE leaves out.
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
    dataset: str = "arcade",
    input_size: int | None = None,
) -> dict:
    """Scores of ``model`` (a path, or a loaded Segmenter) on ``split`` of ``dataset`` (arcade | cimat) at native
    resolution (or, with ``input_size``, brought to that model grid and back, as plan.py's ``input_size``); per-image
    lists under ``per_image``."""
    from tqdm import tqdm

    from angionav.data.arcade import list_arcade_names, load_arcade_sample
    from angionav.data.cimat import list_cimat_pairs, load_cimat_pair
    from angionav.data.errors import DatasetError
    from angionav.segmentation.inference import Segmenter

    seg = model if isinstance(model, Segmenter) else Segmenter.from_run(model, "cpu", tile_size=tile_size, tta=tta)
    if dataset == "arcade":
        names = list_arcade_names(root, split)[: max_images or None]

        def load(name):
            sample = load_arcade_sample(root, split, name)
            return sample.image, sample.mask

    elif dataset == "cimat":
        pairs = {p[0].stem: p for p in list_cimat_pairs(root, split)}
        names = list(pairs)[: max_images or None]

        def load(name):
            return load_cimat_pair(*pairs[name])

    else:
        raise DatasetError(f"unknown dataset '{dataset}': choose arcade or cimat")
    tp = fp = fn = 0
    per: dict[str, list] = {"name": [], "dice_img": [], "cldice": [], "betti0": [], "hd95": []}
    for name in tqdm(names, disable=not progress, file=sys.stderr):
        image, mask = load(name)
        pred = seg.probs_at_image_size(image, input_size) >= seg.threshold
        c = M.confusion_counts(pred, mask)
        tp, fp, fn = tp + c.tp, fp + c.fp, fn + c.fn
        per["name"].append(name)
        per["dice_img"].append(M.dice_from_counts(*c))
        per["cldice"].append(M.cl_dice(pred, mask))
        per["betti0"].append(M.betti0_error(pred, mask))
        per["hd95"].append(M.hd95(pred, mask))
    out = {
        "model": str(getattr(model, "run_id", "") or model),
        "dataset": dataset,
        "split": split,
        "n_images": len(names),
        "threshold": seg.threshold,
        "tta": seg.tta,
        "model_grid": input_size or ("native" if seg.input_size is None else seg.input_size),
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
    parser.add_argument("--dataset", default="arcade", choices=("arcade", "cimat"))
    parser.add_argument(
        "--root",
        default=None,
        help="the dataset's folder (default ../shared/data/arcade or ../shared/data/cimat_angios80)",
    )
    parser.add_argument("--split", default="val")
    parser.add_argument("--max-images", type=int, default=None)
    parser.add_argument("--tile-size", type=int, default=None)
    parser.add_argument("--input-size", type=int, default=None, help="model grid (px) to segment at, as plan.py's")
    parser.add_argument("--tta", default="none", help="test-time augmentation: none | flips | dihedral")
    parser.add_argument("--out", default=None, help="write the scores (with per-image lists) as JSON here")
    args = parser.parse_args(argv)
    from angionav.errors import AngionavError

    try:
        root = args.root or {"arcade": "../shared/data/arcade", "cimat": "../shared/data/cimat_angios80"}[args.dataset]
        scores = evaluate_native(
            args.model,
            root,
            args.split,
            args.max_images,
            args.tile_size,
            tta=args.tta,
            dataset=args.dataset,
            input_size=args.input_size,
        )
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
