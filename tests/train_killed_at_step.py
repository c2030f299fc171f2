"""``train.py`` that SIGKILLs itself at a given global step, for the resume tests (never used outside tests).

    python tests/train_killed_at_step.py STEP [train.py overrides ...]

The kill comes at the start of the batch after ``STEP`` optimizer steps, so the checkpoints written up to that
step are on disk and the process dies with no chance to clean up, as under ``kill -9``. The config is the
plain ``train.py`` one (the kill is a callback added here), so the resumed run's config equals the killed one's.
"""

from __future__ import annotations

import os
import signal
import sys

import lightning as L

import angionav.train as train_module
from angionav.cli import train


class KillAtStep(L.Callback):
    def __init__(self, step: int) -> None:
        self.step = step

    def on_train_batch_start(self, trainer: L.Trainer, *args) -> None:
        if trainer.global_step >= self.step:
            os.kill(os.getpid(), signal.SIGKILL)


if __name__ == "__main__":
    kill_step = int(sys.argv.pop(1))
    build = train_module.build_callbacks
    train_module.build_callbacks = lambda cfg, run_dir: [*build(cfg, run_dir), KillAtStep(kill_step)]
    train()
