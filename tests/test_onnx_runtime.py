"""ONNX Runtime for segmentation: the exported network predicts as the torch one; stale or missing pieces are
one-line errors."""

from __future__ import annotations

import builtins

import numpy as np
import pytest

pytest.importorskip("onnxruntime")
pytest.importorskip("onnx")

from test_pipeline import cross_image, darkness_run, tiny_scarunet_run  # noqa: E402

from angionav.errors import AngionavError, ConfigError  # noqa: E402
from angionav.runs import export_run  # noqa: E402
from angionav.segmentation.inference import Segmenter  # noqa: E402


@pytest.fixture(scope="module")
def shipped(tmp_path_factory):
    root = tmp_path_factory.mktemp("onnx")
    return export_run(tiny_scarunet_run(root / "seg"), root / "models" / "tiny", onnx=True)


def test_onnxruntime_predicts_as_torch(shipped):
    image, _ = cross_image()
    torch_probs = Segmenter.from_run(shipped).predict_probs(image)
    onnx_seg = Segmenter.from_run(shipped, runtime="onnxruntime")
    onnx_probs = onnx_seg.predict_probs(image)
    assert (shipped / "model.onnx").is_file() and onnx_probs.shape == torch_probs.shape
    assert np.abs(onnx_probs - torch_probs).max() < 1e-4
    # dynamic height and width: another size than the export's trace size, and one that needs padding
    crop = np.ascontiguousarray(image[:30, :45])
    assert np.abs(onnx_seg.predict_probs(crop) - Segmenter.from_run(shipped).predict_probs(crop)).max() < 1e-4


def test_a_folder_without_model_onnx_is_exported_in_memory(shipped, tmp_path):
    import shutil

    bare = tmp_path / "bare"
    shutil.copytree(shipped, bare)
    (bare / "model.onnx").unlink()
    image, _ = cross_image()
    probs = Segmenter.from_run(bare, runtime="onnxruntime").predict_probs(image)
    assert np.abs(probs - Segmenter.from_run(bare).predict_probs(image)).max() < 1e-4
    assert not (bare / "model.onnx").exists()  # nothing written into the model folder


def test_a_stale_model_onnx_is_refused(shipped, tmp_path):
    import shutil

    import torch

    stale = tmp_path / "stale"
    shutil.copytree(shipped, stale)
    state = torch.load(stale / "model.pt", weights_only=True)
    first = next(k for k, v in state.items() if v.is_floating_point())
    state[first] = state[first] + 1
    torch.save(state, stale / "model.pt")
    with pytest.raises(ConfigError, match="stale"):
        Segmenter.from_run(stale, runtime="onnxruntime")


def test_bad_runtime_values_are_one_line_errors(shipped, monkeypatch):
    with pytest.raises(ConfigError, match="runtime=tensorrt"):
        Segmenter.from_run(shipped, runtime="tensorrt")
    real_import = builtins.__import__

    def no_onnxruntime(name, *args, **kwargs):
        if name == "onnxruntime":
            raise ImportError("no module")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_onnxruntime)
    with pytest.raises(AngionavError, match="needs the onnxruntime package") as err:
        Segmenter.from_run(shipped, runtime="onnxruntime")
    assert "\n" not in str(err.value)


def test_plan_py_with_runtime_onnxruntime_plans_the_torch_route(tmp_path, capsys):
    import json

    import cv2
    from test_bad_input import assert_one_line_error, run_plan

    run = darkness_run(tmp_path / "dark")
    image, _ = cross_image(64)
    cv2.imwrite(str(tmp_path / "img.png"), np.round(image * 255).astype(np.uint8))
    routes = {}
    for runtime in ("torch", "onnxruntime"):
        out = tmp_path / runtime
        args = [f"image={tmp_path / 'img.png'}", "source=[6,32]", "target=[49,6]", "planner=dijkstra"]
        code, err = run_plan([*args, f"segmentation_run={run}", f"runtime={runtime}", f"out_dir={out}"], capsys)
        assert code == 0, err
        routes[runtime] = json.loads(next(out.glob("*.json")).read_text())["route_xy"]
    assert routes["torch"] == routes["onnxruntime"]
    code, err = run_plan([*args, f"segmentation_run={run}", "runtime=tensorrt", f"out_dir={tmp_path}"], capsys)
    assert_one_line_error(code, err, "runtime=tensorrt")
