"""Segmentation metrics against hand-made masks whose answers are worked out in the comments."""

import math

import numpy as np
import pytest
from scipy import ndimage

from angionav.evaluation.metrics import (
    betti0_error,
    cl_dice,
    confusion_counts,
    count_components,
    dice,
    dice_from_counts,
    hausdorff,
    hd95,
    precision,
    recall,
)


def blank(size: int = 64) -> np.ndarray:
    return np.zeros((size, size), dtype=bool)


def test_overlapping_squares_counts_and_overlap():
    # 3x3 squares offset by (1, 1): 2x2 = 4 shared pixels, 5 only in each.
    pred, gt = blank(8), blank(8)
    pred[0:3, 0:3] = True
    gt[1:4, 1:4] = True
    assert confusion_counts(pred, gt) == (4, 5, 5)
    assert dice(pred, gt) == pytest.approx(8 / 18)
    assert precision(pred, gt) == pytest.approx(4 / 9)
    assert recall(pred, gt) == pytest.approx(4 / 9)


def test_over_segmentation_keeps_recall_and_halves_precision():
    # pred 2x4 covers gt 2x2 and 4 more pixels: TP=4, FP=4, FN=0.
    pred, gt = blank(8), blank(8)
    pred[0:2, 0:4] = True
    gt[0:2, 0:2] = True
    assert precision(pred, gt) == pytest.approx(0.5)
    assert recall(pred, gt) == pytest.approx(1.0)
    assert dice(pred, gt) == pytest.approx(8 / 12)


def test_empty_mask_conventions():
    empty, full = blank(8), blank(8)
    full[2:4, 2:4] = True
    assert dice(empty, empty) == 1.0
    assert dice(empty, full) == 0.0
    assert precision(empty, full) == 0.0  # silent on a vessel image is not precise
    assert precision(empty, empty) == 1.0
    assert recall(full, empty) == 0.0
    assert recall(empty, empty) == 1.0
    assert dice_from_counts(0, 0, 0) == 1.0


def test_cldice_line_against_thickened_line_is_one():
    line = blank()
    line[32, 8:56] = True
    # Dilating with a 4-neighbour cross: three pixels thick plus one end cap each side, 3*48 + 2 px;
    # its skeleton is the original line.
    thick = ndimage.binary_dilation(line, structure=ndimage.generate_binary_structure(2, 1))
    assert thick.sum() == 146
    assert cl_dice(thick, line) == pytest.approx(1.0)
    assert cl_dice(line, thick) == pytest.approx(1.0)
    # Pixel Dice sees only a third of the thick vessel: 2*48 / (48 + 146).
    assert dice(line, thick) == pytest.approx(96 / 194)


def test_cldice_half_a_centreline():
    # gt is a 40-pixel line; pred is its first 20 pixels.
    # Tprec = 20/20 = 1, Tsens = 20/40 = 0.5, clDice = 2*1*0.5 / 1.5 = 2/3.
    gt, pred = blank(), blank()
    gt[10, 10:50] = True
    pred[10, 10:30] = True
    assert cl_dice(pred, gt) == pytest.approx(2 / 3)


def test_cldice_disjoint_and_empty():
    a, b = blank(), blank()
    a[10, 10:50] = True
    b[20, 10:50] = True
    assert cl_dice(a, b) == 0.0
    assert cl_dice(blank(), blank()) == 1.0
    assert cl_dice(blank(), a) == 0.0


def test_betti0_counts_a_diagonal_as_one_piece():
    diagonal = blank()
    idx = np.arange(5, 40)
    diagonal[idx, idx] = True  # only corner-connected: 1 component in 8-, 35 in 4-connectivity
    assert count_components(diagonal) == 1


def test_betti0_error_of_broken_lines():
    gt = blank()
    gt[30, 5:60] = True
    broken = gt.copy()
    broken[30, 20:22] = False  # one gap -> 2 pieces
    assert betti0_error(broken, gt) == 1
    three_gaps = gt.copy()
    three_gaps[30, [15, 30, 45]] = False  # 4 pieces
    assert betti0_error(three_gaps, gt) == 3
    assert betti0_error(gt, three_gaps) == 3
    assert betti0_error(blank(), three_gaps) == 4
    assert betti0_error(blank(), blank()) == 0


def test_hd95_two_pixels():
    a, b = blank(), blank()
    a[10, 10] = True
    b[13, 14] = True  # offset (3, 4) -> 5 pixels
    assert hd95(a, b) == pytest.approx(5.0)


def test_hd95_parallel_lines_and_spacing():
    # Two 1-pixel lines 7 rows apart: every boundary pixel is exactly 7 rows from the other line.
    a, b = blank(), blank()
    a[10, 5:50] = True
    b[17, 5:50] = True
    assert hd95(a, b) == pytest.approx(7.0)
    assert hd95(a, b, spacing=(2.0, 1.0)) == pytest.approx(14.0)  # rows are 2 mm apart
    assert hd95(a, b, spacing=(1.0, 2.0)) == pytest.approx(7.0)  # column spacing is irrelevant


def test_hd95_squares_at_known_offset():
    # B is A moved down 3 rows. A translation bounds every boundary distance by 3, and A's whole top
    # row (20 of its 76 boundary pixels, over 5%) is exactly 3 from B's top row: HD95 = HD = 3.
    a, b = blank(), blank()
    a[10:30, 10:30] = True
    b[13:33, 10:30] = True
    assert hd95(a, b) == pytest.approx(3.0)
    assert hausdorff(a, b, percentile=None) == pytest.approx(3.0)


def test_hd95_ignores_a_single_outlier_that_the_maximum_sees():
    # pred = gt line of 100 pixels plus one stray pixel 50 rows away: 1 of 101 directed distances is
    # 50, the rest 0, so the 95th percentile is 0 while the classical Hausdorff distance is 50.
    gt = np.zeros((128, 128), dtype=bool)
    gt[10, 10:110] = True
    pred = gt.copy()
    pred[60, 60] = True
    assert hd95(pred, gt) == pytest.approx(0.0)
    assert hausdorff(pred, gt, percentile=None) == pytest.approx(50.0)


def test_hd95_empty_masks():
    a = blank()
    a[5:10, 5:10] = True
    assert hd95(blank(), blank()) == 0.0
    assert hd95(blank(), a) == pytest.approx(64 * math.sqrt(2))  # the image diagonal
    assert hd95(a, blank(), spacing=(0.5, 0.5)) == pytest.approx(32 * math.sqrt(2))


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError, match="shapes differ"):
        dice(blank(8), blank(9))
    with pytest.raises(ValueError, match="2D mask"):
        cl_dice(np.zeros((1, 8, 8), bool), np.zeros((1, 8, 8), bool))
    with pytest.raises(ValueError, match="spacing"):
        hd95(blank(8), blank(8), spacing=(1.0,))
