"""Behind ``./evaluate.py``: check the request, build one table, and report user errors in one line."""
from __future__ import annotations

import logging
import sys
from pathlib import Path

from omegaconf import DictConfig, ListConfig, OmegaConf

import angionav
from angionav.data.errors import DatasetError
from angionav.evaluation.runs import RunError
from angionav.evaluation.segmentation_eval import SPLITS, evaluate_segmentation, write_segmentation_table
from angionav.evaluation.tables import git_commit, write_rate_table

log = logging.getLogger(__name__)

SEGMENTATION_TABLES = ("table1", "table2", "sweep")
TABLES = (*SEGMENTATION_TABLES, "table3")


class EvaluationConfigError(ValueError):
    """The evaluation request itself is wrong (unknown table or split, no runs given)."""


def _runs(cfg: DictConfig) -> str | list[str]:
    runs = cfg.get("runs")
    if isinstance(runs, ListConfig):
        runs = [str(r) for r in OmegaConf.to_container(runs)]
    if not runs:
        raise EvaluationConfigError("no runs given: pass run directories, globs or a sweep directory, "
                                    "e.g. runs='runs/table1_cpu/*/*'")
    return runs


def _table3(cfg: DictConfig) -> tuple[Path, Path]:
    try:
        from angionav.planning.table3 import run_table3
    except ModuleNotFoundError as err:
        if err.name not in ("angionav.planning.table3", "angionav.planning"):
            raise
        raise EvaluationConfigError("table=table3 needs angionav.planning.table3.run_table3, "
                                    "which this checkout does not have") from err
    rows = run_table3(**OmegaConf.to_container(cfg.table3, resolve=True))
    commit = git_commit(Path(angionav.__file__).resolve().parent)
    rows = [{**row, "commit": row.get("commit", commit)} for row in rows]
    return write_rate_table(rows, cfg.get("name") or "table3", cfg.out_dir)


def run(cfg: DictConfig) -> tuple[Path, Path]:
    """Build the table ``cfg.table`` asks for; returns (csv_path, tex_path). See conf/evaluate.yaml."""
    if cfg.table not in TABLES:
        raise EvaluationConfigError(f"unknown table '{cfg.table}': choose one of {', '.join(TABLES)}")
    if cfg.table == "table3":
        return _table3(cfg)
    if cfg.split not in SPLITS:
        raise EvaluationConfigError(f"unknown split '{cfg.split}': choose one of {', '.join(SPLITS)}")
    rows = evaluate_segmentation(
        _runs(cfg), split=cfg.split, data_override=OmegaConf.to_container(cfg.data_override, resolve=True),
        fps=cfg.fps.enabled, max_images=cfg.max_images, device=cfg.device, checkpoint=str(cfg.checkpoint),
        fps_warmup=cfg.fps.warmup, fps_repeats=cfg.fps.repeats, fps_rounds=cfg.fps.rounds,
        reference=cfg.fps.reference)
    paths = write_segmentation_table(rows, cfg.table, cfg.out_dir, cfg.get("name"))
    log.info("%s: %d runs -> %s, %s", cfg.table, len(rows), *paths)
    return paths


def main(cfg: DictConfig) -> None:
    """``run(cfg)``; a user error (bad request, missing run, config, checkpoint or data) becomes one line
    on stderr and exit status 2, without a traceback."""
    try:
        csv_path, tex_path = run(cfg)
    except (EvaluationConfigError, RunError, DatasetError) as err:
        message = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        print(f"evaluate.py: error: {message}", file=sys.stderr)
        sys.exit(2)
    print(f"wrote {csv_path} and {tex_path}")
