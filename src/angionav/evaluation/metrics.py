"""Segmentation metrics on binary masks: overlap, centreline overlap, topology, boundary distance.

All functions take numpy masks of shape (H, W) (anything truthy is foreground) and return
Python floats or ints. The graph stage builds its vessel graph from the mask's skeleton, so
overlap (Dice) alone is not enough: ``cl_dice`` measures whether centrelines are kept,
``betti0_error`` whether the tree breaks into pieces, ``hd95`` how far boundaries stray.

Empty masks are defined explicitly, in the docstring of each metric, so that a mean over a
split never silently turns into NaN.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import torch
from skimage.measure import label
from skimage.morphology import skeletonize


class Counts(NamedTuple):
    """Pixel counts of a binary prediction against ground truth."""

    tp: int
    fp: int
    fn: int


def _as_bool(mask: np.ndarray, name: str) -> np.ndarray:
    mask = np.asarray(mask)
    if mask.ndim != 2:
        raise ValueError(f"{name} must be a 2D mask (H, W), got shape {mask.shape}")
    return mask.astype(bool, copy=False)


def _check_pair(pred: np.ndarray, gt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pred, gt = _as_bool(pred, "pred"), _as_bool(gt, "gt")
    if pred.shape != gt.shape:
        raise ValueError(f"pred and gt shapes differ: {pred.shape} vs {gt.shape}")
    return pred, gt


def confusion_counts(pred: np.ndarray, gt: np.ndarray) -> Counts:
    """True positive, false positive and false negative pixel counts.

    Args:
        pred: predicted mask (H, W).
        gt: ground-truth mask (H, W).
    """
    pred, gt = _check_pair(pred, gt)
    return Counts(
        tp=int(np.count_nonzero(pred & gt)),
        fp=int(np.count_nonzero(pred & ~gt)),
        fn=int(np.count_nonzero(~pred & gt)),
    )


def dice_from_counts(tp: int, fp: int, fn: int) -> float:
    """Dice = 2TP / (2TP + FP + FN); 1.0 when both masks are empty (nothing to find, nothing wrong)."""
    denom = 2 * tp + fp + fn
    return 1.0 if denom == 0 else 2.0 * tp / denom


def precision_from_counts(tp: int, fp: int, fn: int) -> float:
    """Precision = TP / (TP + FP).

    With no predicted foreground: 1.0 if the ground truth is empty too, else 0.0 (a model that
    predicts nothing on a vessel image is not precise, it is silent).
    """
    if tp + fp == 0:
        return 1.0 if fn == 0 else 0.0
    return tp / (tp + fp)


def recall_from_counts(tp: int, fp: int, fn: int) -> float:
    """Recall = TP / (TP + FN); with empty ground truth: 1.0 if nothing was predicted, else 0.0."""
    if tp + fn == 0:
        return 1.0 if fp == 0 else 0.0
    return tp / (tp + fn)


def dice(pred: np.ndarray, gt: np.ndarray) -> float:
    """Dice coefficient of two (H, W) masks, in [0, 1]; see :func:`dice_from_counts`."""
    return dice_from_counts(*confusion_counts(pred, gt))


def precision(pred: np.ndarray, gt: np.ndarray) -> float:
    """Pixel precision of two (H, W) masks, in [0, 1]; see :func:`precision_from_counts`."""
    return precision_from_counts(*confusion_counts(pred, gt))


def recall(pred: np.ndarray, gt: np.ndarray) -> float:
    """Pixel recall (sensitivity) of two (H, W) masks, in [0, 1]; see :func:`recall_from_counts`."""
    return recall_from_counts(*confusion_counts(pred, gt))


def cl_dice(pred: np.ndarray, gt: np.ndarray) -> float:
    """Centreline Dice (Shit et al., CVPR 2021), in [0, 1].

    Tprec = |S(pred) & gt| / |S(pred)|, Tsens = |S(gt) & pred| / |S(gt)|, clDice is their harmonic
    mean; S is the morphological skeleton (``skimage.morphology.skeletonize``). A thickened copy of
    a line scores 1.0 against the line, though its pixel Dice is low.

    Empty cases: both masks empty -> 1.0; exactly one empty -> 0.0.
    """
    pred, gt = _check_pair(pred, gt)
    if not pred.any() and not gt.any():
        return 1.0
    if not pred.any() or not gt.any():
        return 0.0
    skel_pred, skel_gt = skeletonize(pred), skeletonize(gt)
    # skeletonize keeps at least one pixel of every non-empty component; max(., 1) only guards.
    tprec = np.count_nonzero(skel_pred & gt) / max(np.count_nonzero(skel_pred), 1)
    tsens = np.count_nonzero(skel_gt & pred) / max(np.count_nonzero(skel_gt), 1)
    if tprec + tsens == 0:
        return 0.0
    return 2.0 * tprec * tsens / (tprec + tsens)


def count_components(mask: np.ndarray) -> int:
    """Number of 8-connected foreground components (Betti-0) of an (H, W) mask."""
    mask = _as_bool(mask, "mask")
    # connectivity=2 in 2D is the full 3x3 neighbourhood (8-connectivity): a vessel that thins to
    # a diagonal step is one piece, as it is for the skeleton and the graph built on it.
    return int(label(mask, connectivity=2, return_num=True)[1])


def betti0_error(pred: np.ndarray, gt: np.ndarray) -> int:
    """|#components(pred) - #components(gt)| with 8-connectivity; 0 for two empty masks."""
    pred, gt = _check_pair(pred, gt)
    return abs(count_components(pred) - count_components(gt))


def hausdorff(
    pred: np.ndarray,
    gt: np.ndarray,
    percentile: float | None = 95.0,
    spacing: Sequence[float] = (1.0, 1.0),
) -> float:
    """Symmetric (percentile) Hausdorff distance between mask boundaries, in spacing units.

    Boundaries are the masks minus their 4-connected erosion; distances are Euclidean, scaled by
    ``spacing = (s_row, s_col)`` (mm per pixel; (1, 1) gives pixels). The value is
    max(P(d(pred -> gt)), P(d(gt -> pred))) with P the given percentile of each directed set of
    boundary distances (``monai.metrics.compute_hausdorff_distance``); ``percentile=None`` is the
    classical maximum.

    Empty cases: both empty -> 0.0; exactly one empty -> the image diagonal
    sqrt((H*s_row)^2 + (W*s_col)^2), the largest distance the field of view allows, so that a
    missed image is penalised maximally but a mean over a split stays finite.
    """
    from monai.metrics import compute_hausdorff_distance

    pred, gt = _check_pair(pred, gt)
    if len(spacing) != 2:
        raise ValueError(f"spacing must be (s_row, s_col), got {spacing}")
    if not pred.any() and not gt.any():
        return 0.0
    if not pred.any() or not gt.any():
        height, width = pred.shape
        return float(np.hypot(height * spacing[0], width * spacing[1]))
    with warnings.catch_warnings():
        # MONAI warns about its own internal use of a deprecated argument.
        warnings.simplefilter("ignore", FutureWarning)
        value = compute_hausdorff_distance(
            torch.from_numpy(pred)[None, None],
            torch.from_numpy(gt)[None, None],
            include_background=True,
            percentile=percentile,
            spacing=[float(s) for s in spacing],
        )
    return float(value.item())


def hd95(pred: np.ndarray, gt: np.ndarray, spacing: Sequence[float] = (1.0, 1.0)) -> float:
    """95th-percentile symmetric Hausdorff distance; see :func:`hausdorff` (spacing units)."""
    return hausdorff(pred, gt, percentile=95.0, spacing=spacing)
