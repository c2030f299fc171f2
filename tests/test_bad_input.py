"""Every bad input gets one line on stderr, ``error: ...``, exit status 2 and no traceback.

Most cases call ``plan.run`` (what ``plan.py``'s Hydra main calls) in-process; the config-key case and a
missing file also run ``plan.py`` as a subprocess, exactly as a user would.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from PIL import Image
from test_pipeline import cross_image, darkness_run, write_run

from angionav.errors import InputImageError
from angionav.pipeline import Pipeline

REPO = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("plan_entry", REPO / "plan.py")
plan_entry = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(plan_entry)


def run_plan(overrides: list[str], capsys) -> tuple[int, str]:
    """(exit status, stderr) of ``plan.py <overrides>`` run in-process."""
    try:
        plan_entry.check_overrides(overrides)
        with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
            cfg = compose("plan", overrides=overrides)
        code = plan_entry.run(cfg)
    except SystemExit as stop:
        code = stop.code
    return code, capsys.readouterr().err


def assert_one_line_error(code: int, err: str, *needles: str) -> None:
    assert code == 2, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in lines[0], lines[0]


@pytest.fixture
def cross_files(tmp_path: Path) -> tuple[Path, Path]:
    image, mask = cross_image(64)
    cv2.imwrite(str(tmp_path / "img.png"), np.round(image * 255).astype(np.uint8))
    cv2.imwrite(str(tmp_path / "mask.png"), mask.astype(np.uint8) * 255)
    return tmp_path / "img.png", tmp_path / "mask.png"


def base(image: Path, mask: Path | None = None, source=(6, 32), target=(49, 6)) -> list[str]:
    out = [
        f"image={image}",
        f"source=[{source[0]},{source[1]}]",
        f"target=[{target[0]},{target[1]}]",
        "planner=dijkstra",
        f"out_dir={image.parent / 'out'}",
    ]
    return out + ([f"mask={mask}", "segmentation_run=null"] if mask else [])


def _write_bad_image(tmp_path: Path, kind: str) -> Path:
    path = tmp_path / f"{kind}.png"
    if kind == "empty":
        path.write_bytes(b"")
    elif kind == "text":
        path.write_text("patient notes, not an image\n")
    elif kind == "truncated":
        Image.fromarray(np.random.default_rng(0).integers(0, 255, (64, 64), dtype=np.uint8)).save(path)
        path.write_bytes(path.read_bytes()[:300])
    elif kind == "two_channels":
        Image.fromarray(np.zeros((64, 64, 2), np.uint8), mode="LA").save(path)
    elif kind == "colour":
        rgb = np.zeros((64, 64, 3), np.uint8)
        rgb[..., 2] = 255
        Image.fromarray(rgb).save(path)
    elif kind == "too_small":
        Image.fromarray(np.zeros((8, 64), np.uint8)).save(path)
    return path


@pytest.mark.parametrize(
    "kind, needle",
    [
        ("missing", "image file not found"),
        ("empty", "image file is empty"),
        ("text", "not a supported image (PNG, JPEG, TIFF or DICOM)"),
        ("truncated", "truncated or corrupt"),
        ("two_channels", "has 2 channels"),
        ("colour", "is a colour image"),
        ("too_small", "image is 64x8 pixels"),
    ],
)
def test_bad_image_files(tmp_path: Path, capsys, kind: str, needle: str) -> None:
    path = tmp_path / "nope.png" if kind == "missing" else _write_bad_image(tmp_path, kind)
    _, mask = cross_image(64)
    cv2.imwrite(str(tmp_path / "mask.png"), mask.astype(np.uint8) * 255)
    assert_one_line_error(*run_plan(base(path, tmp_path / "mask.png"), capsys), needle, path.name)


def test_wrong_array_dimensions_through_the_api() -> None:
    with pytest.raises(InputImageError, match=r"must be \(H, W\) greyscale, got shape \(2, 64, 64\)"):
        Pipeline(None, {}, planner="dijkstra").plan(np.zeros((2, 64, 64)), (1, 1), (2, 2))


def test_no_vessels_in_mask_or_from_the_model(tmp_path: Path, cross_files, capsys) -> None:
    image, _ = cross_files
    cv2.imwrite(str(tmp_path / "blank.png"), np.zeros((64, 64), np.uint8))
    assert_one_line_error(*run_plan(base(image, tmp_path / "blank.png"), capsys), "no vessels found")
    bright = tmp_path / "bright.png"
    cv2.imwrite(str(bright), np.full((64, 64), 230, np.uint8))
    run = darkness_run(tmp_path / "seg")
    assert_one_line_error(
        *run_plan(base(bright) + [f"segmentation_run={run}"], capsys), "no vessels found", "bright.png"
    )


def test_points_far_from_vessels_or_outside(cross_files, capsys) -> None:
    image, mask = cross_files
    assert_one_line_error(
        *run_plan(base(image, mask, source=(60, 60)), capsys),
        "source [60, 60] is",
        "px from the nearest vessel (limit 15 px",
    )
    assert_one_line_error(*run_plan(base(image, mask, target=(80, 6)), capsys), "target [80, 6] is outside the 64x64")
    assert_one_line_error(
        *run_plan(
            base(image, mask)[:1]
            + ["source=[6]", "target=[49,6]", "planner=dijkstra", f"mask={mask}", "segmentation_run=null"],
            capsys,
        ),
        "source must be [x, y]",
    )


def test_points_on_different_components(tmp_path: Path, capsys) -> None:
    m = np.zeros((64, 64), np.uint8)
    cv2.line(m, (5, 15), (58, 15), 255, 3)
    cv2.line(m, (5, 48), (58, 48), 255, 3)
    cv2.line(m, (30, 15), (45, 30), 255, 3)  # a branch on each, so that both pieces have a junction
    cv2.line(m, (30, 48), (45, 60), 255, 3)
    cv2.imwrite(str(tmp_path / "two.png"), 255 - m // 2)
    cv2.imwrite(str(tmp_path / "two_mask.png"), m)
    code, err = run_plan(base(tmp_path / "two.png", tmp_path / "two_mask.png", (10, 15), (50, 48)), capsys)
    assert_one_line_error(
        code, err, "different vessel components", "source on (", "y 15..30", "target on (", "y 48..59"
    )


def test_checkpoint_missing_corrupt_or_mismatched(tmp_path: Path, cross_files, capsys) -> None:
    image, _ = cross_files
    assert_one_line_error(
        *run_plan(base(image) + [f"segmentation_run={tmp_path / 'no_run'}"], capsys), "checkpoint not found", "no_run"
    )
    run = darkness_run(tmp_path / "seg")
    (run / "checkpoints" / "best.ckpt").write_bytes(b"\x00garbage" * 10)
    assert_one_line_error(
        *run_plan(base(image) + [f"segmentation_run={run}"], capsys),
        "is corrupt or not a PyTorch checkpoint",
        "best.ckpt",
    )
    model = {"_target_": "torch.nn.Conv2d", "in_channels": 1, "out_channels": 1, "kernel_size": 3}
    wrong = write_run(tmp_path / "wrong", model, {"weight": torch.zeros(1, 1, 1, 1), "bias": torch.zeros(1)})
    assert_one_line_error(
        *run_plan(base(image) + [f"segmentation_run={wrong}"], capsys), "does not fit the model in its config"
    )
    assert_one_line_error(
        *run_plan(
            base(image, image)[:-2] + ["planner=gat", "segmentation_run=null", "reasoning_run=null", f"mask={image}"],
            capsys,
        ),
        "planner 'gat' needs a reasoning model",
    )


def test_mask_of_another_size(tmp_path: Path, cross_files, capsys) -> None:
    image, _ = cross_files
    cv2.imwrite(str(tmp_path / "big_mask.png"), np.zeros((80, 80), np.uint8))
    assert_one_line_error(
        *run_plan(base(image, tmp_path / "big_mask.png"), capsys), "mask is 80x80 pixels but the image is 64x64"
    )


def _cli(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "NO_ALBUMENTATIONS_UPDATE": "1", "WANDB_MODE": "disabled", "OMP_NUM_THREADS": "1"}
    return subprocess.run(
        [sys.executable, "plan.py", *args], cwd=REPO, capture_output=True, text=True, timeout=1500, env=env
    )


@pytest.mark.integration
def test_cli_unknown_config_key_and_missing_file(tmp_path: Path) -> None:
    proc = _cli("no_such_key=1")
    assert_one_line_error(proc.returncode, proc.stderr, "config:", "no_such_key", "conf/plan.yaml")
    proc = _cli(f"image={tmp_path / 'absent.png'}", "source=[1,2]", "target=[3,4]", f"out_dir={tmp_path}")
    assert_one_line_error(proc.returncode, proc.stderr, "image file not found", "absent.png")


@pytest.mark.integration
def test_cli_plans_a_route(tmp_path: Path, cross_files) -> None:
    image, mask = cross_files
    proc = _cli(*base(image, mask))
    assert proc.returncode == 0, proc.stderr
    assert (image.parent / "out" / "img_png_dijkstra.json").is_file() and "px," in proc.stdout


def test_batch_mode_plans_cases_and_reports_failures(tmp_path: Path, cross_files, capsys) -> None:
    import json

    image, mask = cross_files
    lines = [
        {"id": "good", "image": image.name, "mask": mask.name, "source": [6, 32], "target": [49, 6]},
        {"id": "far", "image": image.name, "mask": mask.name, "source": [60, 60], "target": [49, 6]},
        {
            "id": "ph",
            "image": "phantom:3",
            "source": [0, 0],
            "target": [1, 1],
            "meta": {"phantom_config": {"size": 64}},
        },
    ]
    cases = tmp_path / "cases.jsonl"
    cases.write_text("\n".join(json.dumps(x) for x in lines) + "\n")
    code, err = run_plan(
        [f"cases={cases}", "segmentation_run=null", "planner=dijkstra", f"out_dir={tmp_path / 'batch'}"], capsys
    )
    assert code == 2 and "Traceback" not in err
    errors = err.strip().splitlines()
    assert len(errors) == 2 and errors[0].startswith("error: case far (line 2): source [60, 60]")
    assert errors[1].startswith("error: case ph (line 3): source [0, 0]")
    record = json.loads((tmp_path / "batch" / "good_dijkstra.json").read_text())
    assert record["source_xy"] == [6, 32] and len(record["route_xy"]) > 10


def test_nothing_to_plan(capsys) -> None:
    assert_one_line_error(*run_plan([], capsys), "give image=<file> source=[x,y] target=[x,y], or cases=<file.jsonl>")
    assert_one_line_error(*run_plan(["cases=/nonexistent/cases.jsonl"], capsys), "cases file not found")


def test_unusable_device(cross_files, capsys) -> None:
    image, _ = cross_files
    run = darkness_run(image.parent / "seg")
    code, err = run_plan(base(image) + [f"segmentation_run={run}", "device=tpu9"], capsys)
    assert_one_line_error(code, err, "device: Invalid device string: 'tpu9'")
    if not torch.cuda.is_available():
        code, err = run_plan(base(image) + [f"segmentation_run={run}", "device=cuda"], capsys)
        assert_one_line_error(code, err, "device=cuda but no CUDA GPU is available")
