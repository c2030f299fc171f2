"""Via points: a route planned leg by leg through points the user gives (``Pipeline.plan(via_xy=...)``, ``via=``)."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from test_bad_input import assert_one_line_error, run_plan

from angionav.errors import PointError
from angionav.pipeline import Pipeline
from angionav.planning import PlannedRoute, concat_routes


def loop_image(size: int = 96) -> tuple[np.ndarray, np.ndarray]:
    """(image, mask): a vessel that splits into a short upper and a long lower arc and joins again."""
    m = np.zeros((size, size), np.uint8)
    cv2.line(m, (4, 40), (24, 40), 1, 3)
    cv2.line(m, (72, 40), (92, 40), 1, 3)
    cv2.line(m, (24, 40), (72, 40), 1, 3)  # the short way
    cv2.polylines(m, [np.array([[24, 40], [30, 80], [66, 80], [72, 40]], np.int32)], False, 1, 3)  # the long way
    return np.where(m > 0, 0.25, 0.8).astype(np.float32), m.astype(bool)


def _near(route_rc: np.ndarray, xy) -> float:
    return float(np.linalg.norm(np.asarray(route_rc, float) - (xy[1], xy[0]), axis=1).min())


def test_a_via_point_takes_the_route_the_way_it_names():
    image, mask = loop_image()
    pipe = Pipeline(None, {}, planner="dijkstra")
    source, target, via = (6, 40), (90, 40), (48, 80)
    direct = pipe.plan(image, source, target, mask=mask)
    assert _near(direct.route_pixels_rc, via) > 30  # the shortest route takes the upper arc
    result = pipe.plan(image, source, target, mask=mask, via_xy=[via])
    assert _near(result.route_pixels_rc, via) <= 2.0 and result.via_rc == [(80.0, 48.0)]
    path = result.route_pixels_rc
    assert _near(path[:1], source) <= 2.0 and _near(path[-1:], target) <= 2.0
    assert (np.abs(np.diff(path, axis=0)).max(1) <= 1).all()  # one 8-connected path, the legs joined
    assert result.length > direct.length + 40
    assert result.to_json()["via_xy"] == [[48.0, 80.0]]


def test_concat_routes_joins_paths_once_and_multiplies_choice_probabilities():
    def leg(path, nodes, p):
        path = np.asarray(path)
        return PlannedRoute(
            "gat_verified", 1.5, nodes, [len(nodes)], path, path.astype(float), len(path), [], 0.5, 1.0, p
        )

    a, b = leg([[0, 0], [0, 1]], [3, 4], 0.5), leg([[0, 1], [1, 2]], [4, 7], 0.8)
    r = concat_routes([a, b])
    assert r.pixel_path.tolist() == [[0, 0], [0, 1], [1, 2]] and r.nodes == [3, 4, 7]
    assert r.cost == 3.0 and r.choice_probability == pytest.approx(0.4)
    assert (r.source_snap_px, r.target_snap_px) == (0.5, 1.0)
    assert concat_routes([a, leg([[5, 5]], [9], None)]).choice_probability is None
    with pytest.raises(ValueError):
        concat_routes([])


@pytest.mark.parametrize(
    ("via", "needle"),
    [([48, 80], "list of [x, y] points"), ([[48, "a"]], "via point 1"), ([[2, 2]], "via point 1 [2, 2] is")],
)
def test_bad_via_points_are_one_line_errors(via, needle):
    image, mask = loop_image()
    with pytest.raises(PointError, match=needle.replace("[", r"\[").replace("]", r"\]")):
        Pipeline(None, {}, planner="dijkstra", max_point_distance_px=5).plan(
            image, (6, 40), (90, 40), mask=mask, via_xy=via
        )


def test_plan_cli_via(tmp_path, capsys):
    image, mask = loop_image()
    cv2.imwrite(str(tmp_path / "img.png"), np.round(image * 255).astype(np.uint8))
    cv2.imwrite(str(tmp_path / "mask.png"), mask.astype(np.uint8) * 255)
    args = [
        f"image={tmp_path / 'img.png'}",
        f"mask={tmp_path / 'mask.png'}",
        "segmentation_run=null",
        "source=[6,40]",
        "target=[90,40]",
        "planner=dijkstra",
        f"out_dir={tmp_path / 'out'}",
    ]
    code, err = run_plan([*args, "via=[[48,80]]"], capsys)
    assert code == 0, err
    record = json.loads((tmp_path / "out" / "img_png_dijkstra.json").read_text())
    assert record["via_xy"] == [[48.0, 80.0]] and _near(np.asarray(record["route_pixels_xy"])[:, ::-1], (48, 80)) <= 2
    assert_one_line_error(*run_plan([*args, "via=[48,80]"], capsys), "via must be a list of [x, y] points")
    line = {"id": "a", "image": "img.png", "mask": "mask.png", "source": [6, 40], "target": [90, 40]}
    (tmp_path / "c.jsonl").write_text(
        "\n".join(
            json.dumps(x) for x in (line, {**line, "id": "b", "via": [[48, 80]]}, {**line, "id": "c", "via": [48]})
        )
    )
    batch = [f"cases={tmp_path / 'c.jsonl'}", "planner=dijkstra", "segmentation_run=null", f"out_dir={tmp_path / 'b'}"]
    code, err = run_plan(batch, capsys)
    assert code == 2 and "line 3: via point 1 must be [x, y]" in err, err  # the bad line alone fails
    far = {
        c: _near(
            np.asarray(json.loads((tmp_path / "b" / f"{c}_dijkstra.json").read_text())["route_pixels_xy"])[:, ::-1],
            (48, 80),
        )
        for c in "ab"
    }
    assert far["a"] > 30 and far["b"] <= 2  # the case's own via point, and only there
    code, err = run_plan([*batch, "via=[[48,80]]"], capsys)
    assert_one_line_error(code, err, "in a cases file give a case its")
