"""Plan a guidewire route: ``python plan.py image=<file> source=[x,y] target=[x,y]`` (see conf/plan.yaml).

Batch mode: ``python plan.py cases=<file.jsonl>``. A user error prints ``error: <one line>`` on stderr and
exits with status 2; so does a config key that does not exist.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import hydra
from omegaconf import DictConfig

CONF = Path(__file__).resolve().parent / "conf"
EXIT_USER_ERROR = 2


def fail(message: str) -> None:
    """Print ``error: <message>`` (one line) to stderr and exit with status 2."""
    print(f"error: {' '.join(str(message).split())}", file=sys.stderr)
    raise SystemExit(EXIT_USER_ERROR)


def check_overrides(overrides: list[str]) -> None:
    """Compose conf/plan.yaml with the command line's overrides; a bad key or syntax fails in one line."""
    from hydra import compose, initialize_config_dir
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    plain = [o for o in overrides if not o.startswith("-")]
    try:
        with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
            compose("plan", overrides=plain, return_hydra_config=True)
    except (HydraException, OmegaConfBaseException) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        cause = str(exc.__cause__).splitlines()[0] if exc.__cause__ else ""
        hint = f"valid keys are in {CONF.name}/plan.yaml"
        fail(f"config: {first} {cause}".strip() + f" ({hint})")


def _cases(cfg: DictConfig) -> list[dict]:
    """The cases to plan: the command line's one image, or every line of ``cfg.cases``."""
    from angionav.errors import ConfigError

    if cfg.cases is None:
        if cfg.image is None or cfg.source is None or cfg.target is None:
            raise ConfigError("give image=<file> source=[x,y] target=[x,y], or cases=<file.jsonl>")
        return [dict(name=f"{Path(str(cfg.image)).stem}_route", image=str(cfg.image), mask=cfg.mask,
                     source=list(cfg.source), target=list(cfg.target), spacing=cfg.spacing)]
    from angionav.planning.cases import read_cases

    path = Path(str(cfg.cases))
    if not path.is_file():
        raise ConfigError(f"cases file not found: {path}")
    try:
        cases = read_cases(path)
    except (ValueError, KeyError, TypeError) as exc:
        raise ConfigError(f"cases file {path}: {exc}") from None
    return [dict(name=c.id, image=c.image, mask=c.mask if cfg.use_case_masks else None, case=c,
                 source=[c.source_rc[1], c.source_rc[0]], target=[c.target_rc[1], c.target_rc[0]],
                 spacing=cfg.spacing or c.spacing) for c in cases]


def _inputs(case: dict, cfg: DictConfig) -> dict:
    """Keyword arguments of ``Pipeline.plan`` for one case (built-in ``phantom:`` / ``arcade:`` images load here)."""
    image, mask = case["image"], case["mask"]
    if "case" in case and image.split(":", 1)[0] in ("phantom", "arcade"):
        from angionav.planning.cases import load_inputs

        try:
            loaded = load_inputs(case["case"], Path(str(cfg.cases)).parent, cfg.arcade_root)
        except ValueError as exc:
            from angionav.errors import ConfigError

            raise ConfigError(str(exc)) from None
        image, mask = loaded.image, loaded.mask if cfg.use_case_masks else None
        if case["image"].startswith("phantom:"):  # a phantom knows its spacing in mm
            case = {**case, "spacing": case["spacing"] or loaded.spacing}
    elif "case" in case:
        base = Path(str(cfg.cases)).parent
        image = str(base / image)
        mask = None if mask is None else str(base / mask)
    return dict(image=image, source_xy=case["source"], target_xy=case["target"], mask=mask, frame=cfg.frame,
                spacing=case["spacing"])


def run(cfg: DictConfig) -> int:
    """Plan every case of ``cfg``; returns the exit status (0 all planned, 2 when a case failed)."""
    from angionav.data.io import sniff_format
    from angionav.errors import AngionavError
    from angionav.pipeline import Pipeline, write_outputs

    try:
        cases = _cases(cfg)
        if cfg.cases is None:  # a wrong file name should not wait for the models to load
            for key in ("image", "mask"):
                if cases[0].get(key):
                    sniff_format(cases[0][key])
        pipeline = Pipeline.from_config(cfg)
    except AngionavError as err:
        fail(str(err))
    failed = 0
    for case in cases:
        try:
            result = pipeline.plan(**_inputs(case, cfg))
        except AngionavError as err:
            if len(cases) == 1:
                fail(str(err))
            print(f"error: case {case['name']}: {err}", file=sys.stderr)
            failed += 1
            continue
        png, js = write_outputs(result, cfg.out_dir, case["name"])
        flagged = [c for c in result.crossings if c.uncertain or c.unlikely]
        note = "".join(f"; {'uncertain' if c.uncertain else 'unlikely'} {c.kind} at [{c.rc[1]:.0f}, {c.rc[0]:.0f}] "
                       f"p={c.probability:.2f}" for c in flagged)
        print(f"{case['name']}: {result.length:.1f} {result.length_unit}, {len(result.route.nodes)} nodes, "
              f"{len(result.crossings)} junctions{note}, {1000 * result.timings['total']:.0f} ms -> {png} {js}")
    if len(cases) > 1:
        print(f"planned {len(cases) - failed} of {len(cases)} cases; outputs in {cfg.out_dir}")
    return EXIT_USER_ERROR if failed else 0


@hydra.main(version_base="1.3", config_path="conf", config_name="plan")
def main(cfg: DictConfig) -> None:
    status = run(cfg)
    if status:
        raise SystemExit(status)


if __name__ == "__main__":
    check_overrides(sys.argv[1:])
    main()
