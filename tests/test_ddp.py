"""Scale-out through Lightning DDP: two CPU processes with the gloo backend train one run together."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
import torch
from conftest import REPO

pytestmark = [pytest.mark.slow, pytest.mark.integration]


def test_ddp_two_cpu_processes(tmp_path):
    args = [
        sys.executable,
        str(REPO / "train.py"),
        "trainer=ddp",
        "trainer.devices=2",
        "scale.image_size=64",
        "scale.unet_width=4",
        "scale.batch_size=2",
        "data.num_samples.train=8",
        "data.num_samples.val=4",
        "trainer.max_epochs=1",
        "trainer.enable_progress_bar=false",
        f"hydra.run.dir={tmp_path}",
    ]
    done = subprocess.run(
        args, cwd=REPO, env={**os.environ, "OMP_NUM_THREADS": "1"}, capture_output=True, text=True, timeout=1500
    )
    assert done.returncode == 0, done.stderr[-2000:]
    log = (tmp_path / "train.log").read_text() + done.stderr
    assert "distributed_backend=gloo" in log and "MEMBER: 2/2" in log
    # 8 training images, 2 ranks x batch 2 -> 2 optimiser steps in the epoch (each rank sees half the data)
    assert (
        torch.load(tmp_path / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=False)["global_step"] == 2
    )
