"""Behind ``./evaluate.py``: check the request, build one table, and report user errors in one line."""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import pandas as pd
from omegaconf import DictConfig, ListConfig, OmegaConf

import angionav
from angionav.data.errors import DatasetError
from angionav.errors import AngionavError
from angionav.evaluation.segmentation_eval import SPLITS, evaluate_segmentation, write_segmentation_table
from angionav.evaluation.table3 import PlanningRequestError
from angionav.runs import RunError, git_commit

log = logging.getLogger(__name__)

SEGMENTATION_TABLES = ("table1", "table2", "sweep")
TABLES = (*SEGMENTATION_TABLES, "table3", "junctions", "closed_loop")


class EvaluationConfigError(ValueError):
    """The evaluation request itself is wrong (unknown table or split, no runs given)."""


def _runs(cfg: DictConfig) -> str | list[str]:
    runs = cfg.get("runs")
    if isinstance(runs, ListConfig):
        runs = [str(r) for r in OmegaConf.to_container(runs)]
    if not runs:
        raise EvaluationConfigError(
            "no runs given: pass run directories, globs or a sweep directory, e.g. runs='runs/table1_cpu/*/*'"
        )
    return runs


def _table3(cfg: DictConfig) -> tuple[Path, Path]:
    from angionav.evaluation.table3 import evaluate_table3, write_table3

    opts = OmegaConf.to_container(cfg.table3, resolve=True)
    commit = git_commit(Path(angionav.__file__).resolve().parent)  # the code that runs: read before it runs
    found: list[str] = []  # bad case lines and cases that could not be loaded: left out, the rest still run
    rows, per_case = evaluate_table3(**opts, skipped=found)
    skipped = list(dict.fromkeys(found))  # a case that cannot be loaded is met once per pass over the cases
    for message in skipped:
        print(f"evaluate.py: skipped {message}", file=sys.stderr)
    if not rows:
        raise PlanningRequestError(
            f"no case to tabulate ({len(skipped)} skipped): the rows count crossing cases only, unless "
            "table3.all_routes=true"
        )
    rows = [{**row, "commit": commit} for row in rows]
    name = cfg.get("name") or "table3"
    paths = write_table3(rows, name, cfg.out_dir)
    pd.DataFrame([{**r, "commit": commit} for r in per_case]).to_csv(
        Path(cfg.out_dir) / f"{name}_cases.csv", index=False
    )
    write_command(cfg, Path(cfg.out_dir) / f"{name}_config.yaml", commit, skipped)
    return paths


def _junctions(cfg: DictConfig) -> tuple[Path, Path]:
    from angionav.evaluation.junction_eval import evaluate_junctions, write_junctions

    opts = OmegaConf.to_container(cfg.junctions, resolve=True)
    commit = git_commit(Path(angionav.__file__).resolve().parent)
    skipped: list[str] = []
    rows, records = evaluate_junctions(**opts, skipped=skipped)
    for message in skipped:
        print(f"evaluate.py: skipped {message}", file=sys.stderr)
    name = cfg.get("name") or "junctions"
    paths = write_junctions([{**row, "commit": commit} for row in rows], name, cfg.out_dir)
    pd.DataFrame([{**r, "commit": commit} for r in records]).to_csv(
        Path(cfg.out_dir) / f"{name}_groups.csv", index=False
    )
    write_command(cfg, Path(cfg.out_dir) / f"{name}_config.yaml", commit, skipped)
    return paths


def command_line(cfg: DictConfig) -> str:
    """``python evaluate.py <overrides>`` as given on the command line (Hydra's task overrides), or the
    table alone when composed without Hydra's runtime."""
    try:
        from hydra.core.hydra_config import HydraConfig

        overrides = list(HydraConfig.get().overrides.task)
    except (ImportError, ValueError):
        overrides = [f"table={cfg.table}"]
    quoted = [
        o if all(ch not in o for ch in " {}[]'\"*?$,") else "'" + o.replace("'", "'\\''") + "'" for o in overrides
    ]
    return " ".join(["python evaluate.py", *quoted])


def write_command(cfg: DictConfig, path: Path, commit: str, skipped: list[str] | None = None) -> Path:
    """``<name>_config.yaml`` beside a table: the command, the evaluating commit and the resolved config, and
    the case lines and cases the table left out (``skipped``, one line each), if any."""
    resolved = OmegaConf.to_container(cfg, resolve=True)
    doc = {"command": command_line(cfg), "commit": commit, "config": resolved}
    if skipped:
        doc["skipped"] = list(skipped)
    text = OmegaConf.to_yaml(OmegaConf.create(doc))
    path.write_text(
        "# Written by evaluate.py: rerun the command from the repository root to rebuild the table.\n" + text
    )
    return path


def run(cfg: DictConfig) -> tuple[Path, Path]:
    """Build the table ``cfg.table`` asks for; returns (csv_path, tex_path). See conf/evaluate.yaml."""
    if cfg.table not in TABLES:
        raise EvaluationConfigError(f"unknown table '{cfg.table}': choose one of {', '.join(TABLES)}")
    if cfg.table == "table3":
        return _table3(cfg)
    if cfg.table == "junctions":  # what a transition scorer says at each junction (angionav.evaluation.junction_eval)
        return _junctions(cfg)
    if cfg.table == "closed_loop":  # the simulated robot following each planner's route (angionav.sim)
        from angionav.evaluation.closed_loop import evaluate_closed_loop

        return evaluate_closed_loop(cfg)
    if cfg.split not in SPLITS:
        raise EvaluationConfigError(f"unknown split '{cfg.split}': choose one of {', '.join(SPLITS)}")
    rows = evaluate_segmentation(
        _runs(cfg),
        split=cfg.split,
        data_override=OmegaConf.to_container(cfg.data_override, resolve=True),
        fps=cfg.fps.enabled,
        max_images=cfg.max_images,
        device=cfg.device,
        checkpoint=str(cfg.checkpoint),
        fps_warmup=cfg.fps.warmup,
        fps_repeats=cfg.fps.repeats,
        fps_rounds=cfg.fps.rounds,
        reference=cfg.fps.reference,
    )
    paths = write_segmentation_table(rows, cfg.table, cfg.out_dir, cfg.get("name"))
    log.info("%s: %d runs -> %s, %s", cfg.table, len(rows), *paths)
    return paths


def main(cfg: DictConfig) -> None:
    """``run(cfg)``; a user error (bad request, missing run, config, checkpoint or data) becomes one line
    on stderr and exit status 2, without a traceback."""
    try:
        csv_path, tex_path = run(cfg)
    except (EvaluationConfigError, PlanningRequestError, RunError, DatasetError, AngionavError) as err:
        message = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        print(f"evaluate.py: error: {message}", file=sys.stderr)
        sys.exit(2)
    print(f"wrote {csv_path} and {tex_path}")
