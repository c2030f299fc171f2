"""The entry points start from any folder: ``--help`` of the demo and of evaluate.py run in a temporary folder
outside the repository, where ``conf/`` is not in reach (Hydra finds it through ``angionav.config.conf_dir()``)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from conftest import REPO

ENV = {
    **os.environ,
    "OMP_NUM_THREADS": "1",
    "NO_ALBUMENTATIONS_UPDATE": "1",
    "WANDB_MODE": "disabled",
    "PYTHONPATH": os.pathsep.join(filter(None, [str(REPO / "src"), os.environ.get("PYTHONPATH")])),
}


def _run(args: list[str], cwd) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args], cwd=cwd, env=ENV, capture_output=True, text=True, timeout=1500)


@pytest.mark.integration
def test_demo_help_from_another_folder(tmp_path):
    result = _run(["-m", "angionav.demo", "--help"], tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "usage: python -m angionav.demo" in result.stdout and "--cases" in result.stdout
    assert list(tmp_path.iterdir()) == []  # --help makes no run folders


@pytest.mark.integration
def test_evaluate_help_from_another_folder_composes_the_shipped_config(tmp_path):
    assert not (tmp_path / "conf").exists()
    result = _run([str(REPO / "evaluate.py"), "--help"], tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    # Hydra's help prints the composed evaluate.yaml: its keys and defaults, so conf/ was found
    assert "table: table1" in result.stdout and "checkpoint: best" in result.stdout, result.stdout[-2000:]
