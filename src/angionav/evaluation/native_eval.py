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
``model`` ``baseline:label|all|random|sato`` gives the sanity rows (``BASELINES``) on the same images.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from angionav.evaluation import metrics as M

BASELINES = ("label", "all", "random", "sato")
"""Sanity rows (``model="baseline:<name>"``): the label itself (perfect input), every pixel a vessel (a trivial
baseline), random pixels at the training split's vessel fraction (chance), and the untrained Sato vesselness
filter keeping that fraction of each image's pixels (a classical method; nothing learnt but the fraction)."""


def _pairs(root, split: str, dataset: str, max_images: int | None = None):
    """(names, load) of ``split``: load(name) -> (image (H, W) float32 in [0, 1], mask (H, W) bool)."""
    from angionav.data.errors import DatasetError

    if dataset == "arcade":
        from angionav.data.arcade import list_arcade_names, load_arcade_sample

        def load(name):
            sample = load_arcade_sample(root, split, name)
            return sample.image, sample.mask

        return list_arcade_names(root, split)[: max_images or None], load
    if dataset == "cimat":
        from angionav.data.cimat import list_cimat_pairs, load_cimat_pair

        pairs = {p[0].stem: p for p in list_cimat_pairs(root, split)}
        return list(pairs)[: max_images or None], lambda name: load_cimat_pair(*pairs[name])
    raise DatasetError(f"unknown dataset '{dataset}': choose arcade or cimat")


def _baseline(name: str, root, dataset: str):
    """predict(image, mask) -> bool mask of the sanity row ``name`` (``BASELINES``)."""
    from angionav.data.errors import DatasetError

    if name not in BASELINES:
        raise DatasetError(f"unknown baseline '{name}': choose one of {', '.join(BASELINES)}")
    if name == "label":
        return lambda image, mask: mask
    if name == "all":
        return lambda image, mask: np.ones_like(mask)
    names, load = _pairs(root, "train", dataset)
    fraction = float(np.mean([load(n)[1].mean() for n in names]))  # the training split's, never the scored one's
    if name == "random":
        rng = np.random.default_rng(0)
        return lambda image, mask: rng.random(mask.shape) < fraction

    def sato_top(image, mask):
        from skimage.filters import sato

        v = sato(image, sigmas=(1, 2, 3, 4), black_ridges=True)
        return v >= np.quantile(v, 1.0 - fraction)

    return sato_top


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
    """Scores of ``model`` (a path, a loaded Segmenter, or ``"baseline:<name>"`` of ``BASELINES``) on ``split`` of
    ``dataset`` (arcade | cimat) at native resolution (or, with ``input_size``, brought to that model grid and back,
    as plan.py's ``input_size``); per-image lists under ``per_image``."""
    from tqdm import tqdm

    from angionav.segmentation.inference import Segmenter

    names, load = _pairs(root, split, dataset, max_images)
    if isinstance(model, str) and model.startswith("baseline:"):
        predict, threshold, grid = _baseline(model.split(":", 1)[1], root, dataset), None, "native"
        tta = "none"
    else:
        seg = model if isinstance(model, Segmenter) else Segmenter.from_run(model, "cpu", tile_size=tile_size, tta=tta)
        threshold, tta = seg.threshold, seg.tta
        grid = input_size or ("native" if seg.input_size is None else seg.input_size)

        def predict(image, mask):
            return seg.probs_at_image_size(image, input_size) >= seg.threshold

    tp = fp = fn = 0
    per: dict[str, list] = {"name": [], "dice_img": [], "cldice": [], "betti0": [], "hd95": []}
    for name in tqdm(names, disable=not progress, file=sys.stderr):
        image, mask = load(name)
        pred = predict(image, mask)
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
        "threshold": threshold,
        "tta": tta,
        "model_grid": grid,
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
    parser.add_argument(
        "model", help=f"shipped model folder, run directory or .ckpt, or a sanity row baseline:{'|'.join(BASELINES)}"
    )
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
