"""The skeleton peel (``graph.skeleton_peel_px``): a thin vessel beside a wide one keeps its own centreline, and
nothing else about the graph changes."""

from __future__ import annotations

import cv2
import numpy as np
from scipy import ndimage as ndi

from angionav.graph import build_vessel_graph
from angionav.graph.skeleton import PEEL_WIDE_RADIUS_PX, close_mask, peel_rim, traced_mask


def _tube(shape, points, radius: float) -> np.ndarray:
    """Pixels within ``radius`` px of the polyline through ``points`` ((col, row) pairs)."""
    line = np.ones(shape, np.uint8)
    for a, b in zip(points[:-1], points[1:]):
        cv2.line(line, a, b, 0, 1)
    return ndi.distance_transform_edt(line) <= radius


def _parallel(gap_px: int, thin: float = 1.0, wide: float = 5.0) -> tuple[np.ndarray, int, int]:
    """A wide horizontal tube (radius ``wide``) and a thin branch of it (radius ``thin``) that runs beside it
    with ``gap_px`` background rows between them over columns 60-140, then leaves upwards;
    returns (mask, thin centre row, wide centre row)."""
    wide_row = 70
    thin_row = wide_row - int(wide) - gap_px - int(thin) - 1
    m = _tube((120, 200), [(5, wide_row), (195, wide_row)], wide)
    m |= _tube((120, 200), [(10, wide_row), (40, thin_row - 12), (60, thin_row), (140, thin_row), (180, 10)], thin)
    return m, thin_row, wide_row


def _rows_on_skeleton(graph, cols: range) -> list[set[int]]:
    return [set(np.flatnonzero(graph.skeleton[:, c]).tolist()) for c in cols]


def test_a_thin_vessel_two_pixels_beside_a_wide_one_keeps_its_own_centreline() -> None:
    m, thin_row, wide_row = _parallel(gap_px=2)
    assert close_mask(m, 1)[thin_row + 2, 100], "the closing merges the two tubes (what the peel is for)"
    plain = build_vessel_graph(m, skeleton_peel_px=0.0)
    peeled = build_vessel_graph(m, skeleton_peel_px=1.0)
    cols = range(80, 121)
    # the plain skeleton has one centreline across the merged band, between the two tubes' centres
    assert all(len(rows) == 1 and thin_row + 1 < min(rows) < wide_row - 1 for rows in _rows_on_skeleton(plain, cols))
    # the peeled one has one on each tube, each within a pixel of its own centre
    for rows in _rows_on_skeleton(peeled, cols):
        assert any(abs(r - thin_row) <= 1 for r in rows) and any(abs(r - wide_row) <= 1 for r in rows), rows
    # the lumen is the closing of the whole mask either way: widths and route ends do not change
    np.testing.assert_array_equal(peeled.mask, plain.mask)
    assert peeled.skeleton[peeled.mask].sum() == peeled.skeleton.sum()


def test_thin_branches_stay_attached_to_a_wide_parent() -> None:
    for radius in (0.5, 1.0, 1.5):  # 1-3 px wide
        m = _tube((128, 128), [(5, 64), (122, 64)], 5.0) | _tube((128, 128), [(64, 64), (110, 10)], radius)
        g = build_vessel_graph(m, skeleton_peel_px=1.0)
        n_pieces, _ = cv2.connectedComponents(g.skeleton.astype(np.uint8), connectivity=8)
        assert n_pieces - 1 == 1, f"a branch of radius {radius} px came off its parent"
        assert g.skeleton[10:30, 90:112].any(), f"a branch of radius {radius} px lost its skeleton"


def test_vessels_away_from_wide_ones_are_not_peeled() -> None:
    m = _tube((64, 64), [(5, 20), (60, 40)], 1.9) | _tube((64, 64), [(5, 50), (60, 50)], 1.0)
    assert 1.9 < PEEL_WIDE_RADIUS_PX  # so no disk of that radius fits in either tube
    np.testing.assert_array_equal(peel_rim(m, 1.0), m)
    wide = _tube((64, 64), [(5, 32), (60, 32)], 5.0)
    np.testing.assert_array_equal(peel_rim(wide, 0.0), wide)
    peeled = peel_rim(wide, 1.0)
    assert peeled.sum() < wide.sum() and not (peeled & ~wide).any()


def test_the_peel_never_parts_what_the_closing_joins() -> None:
    # a thin vessel whose only link to the tree is the 2 px gap beside the wide one that the closing bridges
    wide_row, thin_row = 70, 61
    m = _tube((120, 200), [(5, wide_row), (195, wide_row)], 5.0) | _tube(
        (120, 200), [(60, thin_row), (140, thin_row)], 1.0
    )
    n_closed, _ = cv2.connectedComponents(close_mask(m, 1).view(np.uint8), connectivity=8)
    assert n_closed - 1 == 1
    g = build_vessel_graph(m, skeleton_peel_px=1.0)
    n_pieces, _ = cv2.connectedComponents(g.skeleton.view(np.uint8), connectivity=8)
    assert n_pieces - 1 == 1
    # a narrow neck in a wide vessel (two wide stretches joined by 4 px) stays one vessel too
    neck = _tube((64, 160), [(5, 32), (70, 32)], 5.0) | _tube((64, 160), [(90, 32), (155, 32)], 5.0)
    neck |= _tube((64, 160), [(60, 32), (100, 32)], 1.5)
    g = build_vessel_graph(neck, skeleton_peel_px=1.0)
    assert cv2.connectedComponents(g.skeleton.view(np.uint8), connectivity=8)[0] - 1 == 1


def test_a_reasoning_model_plans_on_the_graph_settings_of_its_planning_graph_json(tmp_path) -> None:
    import json
    import shutil
    from pathlib import Path

    import pytest

    from angionav.errors import RunError
    from angionav.reasoning.loading import PLANNING_GRAPH_FILE, Reasoner

    shipped = Path(__file__).resolve().parents[1] / "models" / "phantom_gat"
    if not (shipped / "model.pt").is_file():
        pytest.skip("models/phantom_gat is not shipped in this checkout")
    assert json.loads((shipped / PLANNING_GRAPH_FILE).read_text())["graph"] == {"skeleton_peel_px": 1.0}
    folder = tmp_path / "gat"
    shutil.copytree(shipped, folder)
    (folder / PLANNING_GRAPH_FILE).unlink()
    trained = Reasoner.from_run(folder, choosers=False)
    assert trained.graph_cfg.get("skeleton_peel_px", 0.0) == 0.0  # as its training graphs were built
    (folder / PLANNING_GRAPH_FILE).write_text(json.dumps({"graph": {"skeleton_peel_px": 1.0}}))
    planned = Reasoner.from_run(folder, choosers=False)
    assert planned.graph_cfg["skeleton_peel_px"] == 1.0
    assert {k: v for k, v in planned.graph_cfg.items() if k != "skeleton_peel_px"} == {
        k: v for k, v in trained.graph_cfg.items() if k != "skeleton_peel_px"
    }
    m, thin_row, _ = _parallel(gap_px=2)
    assert planned.build_graph(m, (1.0, 1.0)).skeleton[thin_row, 100]
    assert not trained.build_graph(m, (1.0, 1.0)).skeleton[thin_row, 100]
    for bad in ('{"graph": {"skeleton_peel": 1}}', '{"graph": {"skeleton_peel_px": "wide"}}', "not json"):
        (folder / PLANNING_GRAPH_FILE).write_text(bad)
        with pytest.raises(RunError, match=PLANNING_GRAPH_FILE) as err:
            Reasoner.from_run(folder, choosers=False)
        assert "\n" not in str(err.value)


def test_the_traced_mask_is_the_same_on_the_bounding_box_as_on_the_whole_image() -> None:
    m, _, _ = _parallel(gap_px=2)
    shifted = np.zeros_like(m)
    shifted[44:] = m[:-44]  # the wide tube now runs along the bottom edge
    m = shifted
    assert m[-1].any()
    whole = close_mask(peel_rim(m, 1.0), 1)  # one piece either way: nothing to put back
    np.testing.assert_array_equal(traced_mask(m, 1, "disk", 1.0), whole)
    np.testing.assert_array_equal(traced_mask(m, 1, "disk", 0.0), close_mask(m, 1))
    assert not traced_mask(np.zeros((8, 8), bool), 1, "disk", 1.0).any()
