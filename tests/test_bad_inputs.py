"""The bad-input corpus: plan.py over bad or odd files, points, config values, case lines and runs.

For every bad input: exit status 2, exactly one ``error:`` line, no traceback, nothing written outside
``out_dir``. For odd-but-valid files (16-bit PNG, RGB PNG of a grey image, TIFF, float TIFF, DICOM, a cine
DICOM): the same route as the plain PNG. Runs in-process through plan.py's own functions (``check_overrides``,
then ``run``), with a 1x1-conv "darkness" segmenter (vessel iff intensity < 0.5) or a given mask.
"""

from __future__ import annotations

import json
import struct
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from omegaconf import OmegaConf
from PIL import Image
from test_bad_input import plan_entry, run_plan
from test_io import _write_dicom
from test_pipeline import cross_image, darkness_run, write_run

SRC, TGT = (6, 32), (49, 6)


@pytest.fixture
def world(tmp_path: Path) -> dict:
    """Plain image and mask files, a segmenter run, and an out_dir, all under tmp_path."""
    image, mask = cross_image(64)
    img8 = np.round(image * 255).astype(np.uint8)
    cv2.imwrite(str(tmp_path / "img.png"), img8)
    cv2.imwrite(str(tmp_path / "mask.png"), mask.astype(np.uint8) * 255)
    return {
        "dir": tmp_path,
        "img8": img8,
        "image": tmp_path / "img.png",
        "mask": tmp_path / "mask.png",
        "seg": darkness_run(tmp_path / "seg"),
        "out": tmp_path / "out",
    }


def args(w: dict, image=None, mask=True, source=SRC, target=TGT, seg=False) -> list[str]:
    out = [
        f"image={image or w['image']}",
        f"source=[{source[0]},{source[1]}]",
        f"target=[{target[0]},{target[1]}]",
        "planner=dijkstra",
        f"out_dir={w['out']}",
    ]
    if seg:
        return out + [f"segmentation_run={w['seg']}"]
    return out + ([f"mask={w['mask']}", "segmentation_run=null"] if mask else [])


def _files(root: Path) -> set[Path]:
    return {p for p in root.rglob("*") if p.is_file()}


def assert_refused(w: dict, overrides: list[str], capsys, *needles: str) -> str:
    """plan.py refuses ``overrides``: status 2, one ``error:`` line, no traceback, nothing outside out_dir."""
    before = _files(w["dir"])
    code, err = run_plan(overrides, capsys)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in lines[0], lines[0]
    new = _files(w["dir"]) - before
    assert all(w["out"] in p.parents for p in new), new
    return lines[0]


def _png_header_only(path: Path, width: int, height: int) -> Path:
    """A PNG whose header claims width x height (8-bit grey) and whose data is a few bytes: a decompression bomb."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\x00" * 64)) + chunk(b"IEND", b"")
    )
    return path


BAD_FILES = {
    "missing": (lambda d: d / "absent.png", "image file not found"),
    "empty": (lambda d: (d / "empty.png").write_bytes(b"") and None or d / "empty.png", "image file is empty"),
    "text": (lambda d: (d / "notes.png").write_text("notes") and d / "notes.png", "not a supported image"),
    "directory": (lambda d: (d / "folder.png").mkdir() or d / "folder.png", "got a directory"),
    "bomb_14000": (lambda d: _png_header_only(d / "bomb.png", 14000, 14000), "14000x14000 pixels"),
    "bomb_8000": (lambda d: _png_header_only(d / "big.png", 8000, 8000), "more than the limit of 50 MP"),
    "dicom_no_pixels": (lambda d: _dicom_without_pixels(d / "nopix.dcm"), "has no pixel data"),
    "dicom_garbage": (lambda d: (d / "junk.dcm").write_bytes(b"DICM" * 100) and d / "junk.dcm", "has no pixel data"),
    "tiff_corrupt": (
        lambda d: (d / "bad.tif").write_bytes(b"II*\x00" + b"\x07" * 60) and d / "bad.tif",
        "could not decode TIFF",
    ),
    "nan_float_tiff": (lambda d: _nan_tiff(d / "nan.tif"), "NaN or infinite"),
}


def _dicom_without_pixels(path: Path) -> Path:
    p = _write_dicom(path, np.zeros((32, 32), np.uint16))
    import pydicom

    ds = pydicom.dcmread(p)
    del ds.PixelData
    ds.save_as(p)
    return p


def _nan_tiff(path: Path) -> Path:
    a = np.full((64, 64), 0.5, np.float32)
    a[3, 3] = np.nan
    Image.fromarray(a, mode="F").save(path)
    return path


def test_a_garbled_dicom_is_one_line_without_pydicoms_warnings(world, capsys, caplog) -> None:
    """pydicom both warns and logs the quirks of a garbled file ("Expected implicit VR ..."); the user sees the
    one error line only."""
    import logging
    import warnings

    path = BAD_FILES["dicom_garbage"][0](world["dir"])
    with warnings.catch_warnings(record=True) as seen, caplog.at_level(logging.WARNING):
        warnings.simplefilter("always")
        assert_refused(world, args(world, image=path), capsys, "has no pixel data")
    assert not [w for w in seen if "pydicom" in str(w.filename)], [str(w.message) for w in seen]
    assert not [r for r in caplog.records if r.name.startswith("pydicom")]


@pytest.mark.parametrize("kind", sorted(BAD_FILES))
def test_bad_image_file(world, capsys, kind: str) -> None:
    make, needle = BAD_FILES[kind]
    path = make(world["dir"])
    assert_refused(world, args(world, image=path), capsys, needle, Path(path).name)


@pytest.mark.parametrize("kind", ["bomb_14000", "text", "other_size"])
def test_bad_mask_file(world, capsys, kind: str) -> None:
    d = world["dir"]
    if kind == "other_size":
        cv2.imwrite(str(d / "m80.png"), np.zeros((80, 80), np.uint8))
        path, needle = d / "m80.png", "mask is 80x80 pixels"
    else:
        path, needle = (
            BAD_FILES[kind][0](d),
            "mask: " + {"bomb_14000": "image is 14000x14000"}.get(kind, BAD_FILES[kind][1]),
        )
    over = [o if not o.startswith("mask=") else f"mask={path}" for o in args(world)]
    assert_refused(world, over, capsys, needle)


BAD_VALUES = [
    ("source=12", "source must be [x, y]"),
    ("source='45'", "source must be [x, y]"),
    ("source=[6]", "source must be [x, y]"),
    ("source=[6,32,1]", "source must be [x, y]"),
    ("source=[nan,32]", "two finite numbers"),
    ("target=[49,inf]", "two finite numbers"),
    ("source=[a,b]", "two finite numbers"),
    ("target=[80,6]", "outside the 64x64 image"),
    ("max_point_distance_px=abc", "max_point_distance_px"),
    ("max_point_distance_px=-1", "max_point_distance_px must be in > 0"),
    ("threshold=abc", "threshold"),
    ("threshold=1.5", "threshold must be in (0, 1)"),
    ("uncertain_margin=0.7", "uncertain_margin must be in [0, 0.5]"),
    ("uncertain_margin=-0.1", "uncertain_margin must be in [0, 0.5]"),
    ("frame=abc", "frame"),
    ("frame=3", "frame 3 is out of range"),
    ("spacing=[0,0]", "spacing must be > 0"),
    ("spacing=[-0.3,0.3]", "spacing must be > 0"),
    ("spacing=[nan,0.3]", "spacing must be a finite number"),
    ("spacing=0.3", "spacing must be [s_row, s_col]"),
    ("input_size=0", "input_size must be a positive side"),
    ("input_size=7", "input_size must be a whole number of pixels >= 16"),
    ("input_size=abc", "input_size"),
    ("graph.closing_radius=abc", "graph.closing_radius"),
    ("graph.closing_radius=-1", "graph.closing_radius must be >= 0"),
    ("graph.closing_shape=star", "graph.closing_shape must be one of disk, square"),
    ("+graph.foo=1", "unknown key graph.foo"),
    ("+foo=1", "unknown key foo"),
    ("+max_point_distance=1", "unknown key max_point_distance"),
    ("+planner.options.foo=1", "unknown planner option planner.options.foo"),
    ("planner.options.smoothing_sigma_px=-2", "planner.options.smoothing_sigma_px must be in >= 0"),
    ("planner=nope", "config:"),
    ("max_image_pixels=1000", "more than the limit of 0.001 MP"),
    ("max_image_pixels=0", "max_image_pixels must be >= 1"),
    ("use_case_masks=maybe", "use_case_masks"),
]


@pytest.mark.parametrize("override, needle", BAD_VALUES, ids=[v[0] for v in BAD_VALUES])
def test_bad_value(world, capsys, override: str, needle: str) -> None:
    key = override.lstrip("+").split("=")[0]
    base = [o for o in args(world) if o.split("=")[0] != key]
    assert_refused(world, base + [override], capsys, needle)


def test_no_such_key_without_plus_and_the_distance_in_image_pixels(world, capsys) -> None:
    assert_refused(world, args(world) + ["foo=1"], capsys, "config:", "foo")
    # The mask's nearest pixel to [6, 45] is [6, 34]: 11 image pixels, also when the model grid is coarser or finer.
    for size in ("null", "32", "128"):
        line = assert_refused(
            world, args(world, source=(6, 45)) + ["max_point_distance_px=10", f"input_size={size}"], capsys
        )
        rr, cc = np.nonzero(cv2.imread(str(world["mask"]), cv2.IMREAD_GRAYSCALE))
        expected = np.sqrt((rr - 45.0) ** 2 + (cc - 6.0) ** 2).min()
        assert expected == 11.0 and "is 11.0 px from the nearest vessel (limit 10 px" in line, line


def test_unwritable_out_dir(world, capsys) -> None:
    blocker = world["dir"] / "a_file"
    blocker.write_text("x")
    over = [o for o in args(world) if not o.startswith("out_dir=")]
    code, err = run_plan(over + [f"out_dir={blocker / 'sub'}"], capsys)
    assert (
        code == 2 and err.startswith("error: out_dir") and "not a writable folder" in err and len(err.splitlines()) == 1
    )


def test_runs_missing_or_corrupt(world, capsys) -> None:
    assert_refused(
        world, args(world, mask=False) + [f"segmentation_run={world['dir'] / 'none'}"], capsys, "checkpoint not found"
    )
    bad = darkness_run(world["dir"] / "bad")
    (bad / "checkpoints" / "best.ckpt").write_bytes(b"junk" * 8)
    assert_refused(world, args(world, mask=False) + [f"segmentation_run={bad}"], capsys, "corrupt")
    graph_run = darkness_run(world["dir"] / "graph_run")
    cfg = OmegaConf.load(graph_run / "config.yaml")
    cfg.task = "graph"
    OmegaConf.save(cfg, graph_run / "config.yaml")
    assert_refused(
        world,
        args(world, mask=False) + [f"segmentation_run={graph_run}"],
        capsys,
        "is a reasoning run",
        "not a segmentation run",
    )
    assert_refused(
        world,
        [o for o in args(world) if o != "planner=dijkstra"] + ["planner=gat", f"reasoning_run={world['seg']}"],
        capsys,
        "is a segmentation run",
    )
    nan = write_run(
        world["dir"] / "nan",
        {"_target_": "torch.nn.Conv2d", "in_channels": 1, "out_channels": 1, "kernel_size": 1},
        {"weight": torch.full((1, 1, 1, 1), float("nan")), "bias": torch.zeros(1)},
    )
    assert_refused(world, args(world, mask=False) + [f"segmentation_run={nan}"], capsys, "has NaN or Inf weights")


def test_pure_noise_is_no_route(world, capsys) -> None:
    """Noise through the segmenter marks about half the image (a flood); as a mask, speckle: both refused."""
    rng = np.random.default_rng(0)
    cv2.imwrite(str(world["dir"] / "noise.png"), rng.integers(0, 256, (64, 64), dtype=np.uint8))
    assert_refused(world, args(world, image=world["dir"] / "noise.png", seg=True), capsys, "as vessel", "pure noise")
    speckle = (rng.random((64, 64)) < 0.08).astype(np.uint8) * 255
    speckle[30:34, 4:9] = 255  # a blob under the source so that the point check is not what refuses it
    cv2.imwrite(str(world["dir"] / "speckle.png"), speckle)
    over = [o if not o.startswith("mask=") else f"mask={world['dir'] / 'speckle.png'}" for o in args(world)]
    assert_refused(world, over, capsys, "no vessel tree found", "largest connected structure spans")


# ---------------------------------------------------------------- batch mode: case lines, names, out_dir


def _batch(w: dict, lines: list, capsys, *extra: str) -> tuple[int, str, str]:
    path = w["dir"] / "cases.jsonl"
    path.write_text("".join((x if isinstance(x, str) else json.dumps(x)) + "\n" for x in lines))
    code, err = run_plan(
        [f"cases={path}", "segmentation_run=null", "planner=dijkstra", f"out_dir={w['out']}", *extra], capsys
    )
    return code, err, ""


def good(id_=None, **kw) -> dict:
    case = {"image": "img.png", "mask": "mask.png", "source": list(SRC), "target": list(TGT)}
    return ({} if id_ is None else {"id": id_}) | case | kw


def test_batch_bad_lines_name_their_line_and_the_batch_goes_on(world, capsys) -> None:
    lines = [
        good("a"),
        "{not json",
        {"id": "nokey", "image": "img.png", "source": [6, 32]},
        good("str", source="45"),
        good("nan", source=[6, "x"]),
        "[1, 2]",
        good("b"),
    ]
    path = world["dir"] / "cases.jsonl"
    path.write_text("\n".join(x if isinstance(x, str) else json.dumps(x) for x in lines) + "\n")
    before = _files(world["dir"])
    try:
        plan_entry.check_overrides([f"cases={path}"])
        code = plan_entry.run(
            plan_entry_cfg([f"cases={path}", "segmentation_run=null", "planner=dijkstra", f"out_dir={world['out']}"])
        )
    except SystemExit as stop:
        code = stop.code
    out = capsys.readouterr()
    errors = out.err.strip().splitlines()
    assert code == 2 and "Traceback" not in out.err
    assert [e.split(":", 2)[1].strip() for e in errors] == [f"cases.jsonl line {n}" for n in (2, 3, 4, 5, 6)], errors
    assert "not valid JSON" in errors[0] and "missing required key 'target'" in errors[1]
    assert "source must be [x, y] with two finite numbers" in errors[2] and "must be a JSON object" in errors[4]
    assert "planned 2 of 7 cases; 5 failed" in out.out
    assert {p.name for p in _files(world["dir"]) - before} == {
        "a_dijkstra.png",
        "a_dijkstra.json",
        "b_dijkstra.png",
        "b_dijkstra.json",
    }


def plan_entry_cfg(overrides: list[str]):
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(Path(plan_entry.__file__).parent / "conf"), version_base="1.3"):
        return compose("plan", overrides=overrides)


def test_batch_ids_never_leave_out_dir_nor_overwrite(world, capsys, tmp_path: Path) -> None:
    outside = tmp_path / "victim_dijkstra.json"
    outside.write_text("keep")
    lines = [
        good("../victim"),
        good(str(tmp_path / "victim")),
        good("../../etc/x"),
        good("dup"),
        good("dup"),
        good("DUP"),
        good(),
    ]
    before = _files(world["dir"])
    code, err, _ = _batch(world, lines, capsys)
    assert code == 0, err
    assert outside.read_text() == "keep"
    new = _files(world["dir"]) - before - {world["dir"] / "cases.jsonl"}
    assert all(p.parent == world["out"] for p in new), new
    stems = sorted({p.stem for p in new})
    assert len(stems) == 7 and "dup_dijkstra" in stems and "dup_dijkstra-2" in stems and "DUP_dijkstra-3" in stems
    assert "line7_dijkstra" in stems and "victim_dijkstra" in stems
    # a second planner writes beside the first, never over it
    code, err, _ = _batch(world, [good("dup")], capsys, "planner=heuristic")
    assert code == 0 and (world["out"] / "dup_heuristic.json").is_file()
    assert json.loads((world["out"] / "dup_dijkstra.json").read_text())["planner"] == "dijkstra"


def test_batch_failures_summary_and_empty_files(world, capsys) -> None:
    code, err, _ = _batch(world, [good("far", source=[60, 60]), good("ok")], capsys)
    out = capsys.readouterr()  # already read by run_plan; the summary went to stdout there
    assert code == 2 and err.strip().startswith("error: case far (line 1): source [60, 60]") and not out.err
    for content in ("", "\n  \n"):
        (world["dir"] / "empty.jsonl").write_text(content)
        assert_refused(
            world,
            [
                f"cases={world['dir'] / 'empty.jsonl'}",
                "segmentation_run=null",
                "planner=dijkstra",
                f"out_dir={world['out']}",
            ],
            capsys,
            "has no cases",
        )


def test_batch_case_mask_is_used_unless_use_case_masks_false(world, capsys) -> None:
    """A case's "mask" replaces segmentation; use_case_masks=false segments (here: no model, so it fails)."""
    code, err, _ = _batch(world, [good("m")], capsys)
    assert code == 0, err
    code, err, _ = _batch(world, [good("m")], capsys, "use_case_masks=false")
    assert code == 2 and "no segmentation model configured" in err


def test_batch_unexpected_error_in_one_case_does_not_stop_the_rest(world, capsys, monkeypatch) -> None:
    from angionav.pipeline import Pipeline

    real = Pipeline.plan

    def flaky(self, image, *a, **kw):
        if "boom" in str(image):
            raise RuntimeError("simulated bug")
        return real(self, image, *a, **kw)

    cv2.imwrite(str(world["dir"] / "boom.png"), world["img8"])
    monkeypatch.setattr(Pipeline, "plan", flaky)
    code, err, _ = _batch(world, [good("x", image="boom.png"), good("y")], capsys)
    assert code == 2 and err.strip() == "error: case x (line 1): unexpected RuntimeError: simulated bug"
    assert (world["out"] / "y_dijkstra.json").is_file()


# ---------------------------------------------------------------- odd but valid files: the same route


def _odd_file(w: dict, kind: str) -> Path:
    d, img8 = w["dir"], w["img8"]
    if kind == "png16":
        path = d / "img16.png"
        cv2.imwrite(str(path), img8.astype(np.uint16) * 257)
    elif kind == "rgb":
        path = d / "rgb.png"
        Image.fromarray(np.stack([img8] * 3, axis=-1)).save(path)
    elif kind == "tiff":
        path = d / "img.tif"
        Image.fromarray(img8).save(path)
    elif kind == "tiff_float_rgb":  # Pillow cannot open a 3-sample float TIFF: tifffile reads it
        import tifffile

        path = d / "two.tif"
        tifffile.imwrite(path, np.stack([img8 / 255.0] * 3, axis=-1).astype(np.float32)[..., :3], photometric="rgb")
    elif kind == "dicom":
        path = _write_dicom(d / "img.dcm", img8.astype(np.uint16) * 16)
    else:  # a cine run whose darkest frame is the image
        frames = np.stack([np.full_like(img8, 250), img8, np.full_like(img8, 240)]).astype(np.uint16) * 16
        path = _write_dicom(d / "cine.dcm", frames)
    return path


def _route(w: dict, image: Path, capsys, stem: str) -> list:
    code, err = run_plan(args(w, image=image, seg=True), capsys)
    assert code == 0, err
    return json.loads((w["out"] / f"{stem}_dijkstra.json").read_text())["route_xy"]


@pytest.mark.parametrize("kind", ["png16", "rgb", "tiff", "tiff_float_rgb", "dicom", "cine"])
def test_odd_but_valid_files_give_the_plain_route(world, capsys, kind: str) -> None:
    plain = _route(world, world["image"], capsys, "img_png")
    path = _odd_file(world, kind)
    assert len(plain) > 10
    assert _route(world, path, capsys, f"{path.stem}_{path.suffix[1:]}") == plain


def test_x_png_and_x_dcm_do_not_overwrite_each_other(world, capsys) -> None:
    _route(world, world["image"], capsys, "img_png")
    _route(world, _odd_file(world, "dicom"), capsys, "img_dcm")
    assert json.loads((world["out"] / "img_png_dijkstra.json").read_text())["image"].endswith("img.png")
    assert json.loads((world["out"] / "img_dcm_dijkstra.json").read_text())["image"].endswith("img.dcm")


@pytest.mark.slow
def test_cli_refuses_appended_unknown_keys(world) -> None:
    """The real command line (``python plan.py``): ``+max_point_distance=1`` (a typo) and ``+foo=1`` exit 2."""
    from test_bad_input import _cli

    for extra in ("+max_point_distance=1", "+foo=1"):
        proc = _cli(*args(world), extra)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: config: unknown key")
        assert extra[1:].split("=")[0] in lines[0] and "Traceback" not in proc.stderr
    assert not world["out"].exists() or not any(world["out"].glob("*.json"))
