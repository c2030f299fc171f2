"""Plan a guidewire route: ``python plan.py image=<file> source=[x,y] target=[x,y]`` (see conf/plan.yaml).

Batch mode: ``python plan.py cases=<file.jsonl>``: each case is planned on its own; a bad line or a failed case
prints ``error: ...`` naming it and the batch goes on; a summary line ends it, and the exit status is 2 when any
case failed. A user error prints ``error: <one line>`` on stderr and exits with status 2; so does a config key
that does not exist (with or without ``+``) or a value of the wrong type or range (``angionav.settings``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import hydra
from omegaconf import DictConfig

from angionav.config import conf_dir

CONF = conf_dir()  # the repository's conf/ in a checkout, the installed angionav.conf otherwise
EXIT_USER_ERROR = 2


def fail(message: str) -> None:
    """Print ``error: <message>`` (one line) to stderr and exit with status 2."""
    print(f"error: {' '.join(str(message).split())}", file=sys.stderr)
    raise SystemExit(EXIT_USER_ERROR)


def _config_error(exc: Exception) -> str:
    first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    cause = str(exc.__cause__).splitlines()[0] if exc.__cause__ else ""
    return f"config: {first} {cause}".strip() + f" (valid keys are in {CONF.name}/plan.yaml)"


def check_overrides(overrides: list[str]) -> None:
    """Compose conf/plan.yaml with the command line's overrides and check it against the schema
    (``angionav.settings.PlanSchema``): a bad key (with or without ``+``), type or value fails in one line."""
    from hydra import compose, initialize_config_dir
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    from angionav.errors import AngionavError
    from angionav.settings import validate_plan

    plain = [o for o in overrides if not o.startswith("-")]
    try:
        with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
            cfg = compose("plan", overrides=plain, return_hydra_config=True)
    except (HydraException, OmegaConfBaseException) as exc:
        fail(_config_error(exc))
    try:
        validate_plan(cfg)
    except AngionavError as err:
        fail(str(err))


class _Names:
    """Output stems that never collide within a run: a repeated stem gets ``-2``, ``-3``, ..."""

    def __init__(self) -> None:
        self.used: set[str] = set()

    def __call__(self, name: str) -> str:
        from angionav.outputs import safe_stem

        stem, k = safe_stem(name), 1
        while (stem if k == 1 else f"{stem}-{k}").lower() in self.used:
            k += 1
        out = stem if k == 1 else f"{stem}-{k}"
        self.used.add(out.lower())
        return out


def _cases(cfg: DictConfig) -> tuple[list[dict], list[str]]:
    """(cases to plan, one-line errors of the case lines that could not be read).

    Single mode: the command line's image. Batch mode: every line of ``cfg.cases``; a bad line is reported
    with its line number and the others go on. Output stems: ``<image name>_<ext>_<planner>`` or
    ``<case id>_<planner>``, sanitised (:func:`angionav.outputs.safe_stem`) and made unique in the run.
    """
    from angionav.errors import ConfigError

    planner = str(cfg.planner.name)
    names = _Names()
    if cfg.cases is None:
        if cfg.image is None or cfg.source is None or cfg.target is None:
            raise ConfigError("give image=<file> source=[x,y] target=[x,y], or cases=<file.jsonl>")
        p = Path(str(cfg.image))
        stem = f"{p.stem}_{p.suffix.lstrip('.')}" if p.suffix else p.name
        return [
            dict(
                name=names(f"{stem}_{planner}"),
                label=p.name,
                image=str(cfg.image),
                mask=cfg.mask,
                source=cfg.source,
                target=cfg.target,
                via=cfg.via,
                spacing=cfg.spacing,
            )
        ], []
    from angionav.planning.cases import parse_case_lines

    if cfg.via is not None:
        raise ConfigError('via=[[x,y],...] is for one image=; in a cases file give a case its "via": [[x, y], ...]')
    path = Path(str(cfg.cases))
    if not path.is_file():
        raise ConfigError(f"cases file not found: {path}")
    try:
        lines = parse_case_lines(path)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    if not lines:
        raise ConfigError(f"cases file {path} has no cases (it is empty or blank): one JSON object per line")
    cases, errors = [], []
    for n, c in lines:
        if isinstance(c, str):
            errors.append(c)
            continue
        cases.append(
            dict(
                name=names(f"{c.id}_{planner}"),
                label=f"{c.id} (line {n})",
                image=c.image,
                mask=c.mask if cfg.use_case_masks else None,
                case=c,
                source=[c.source_rc[1], c.source_rc[0]],
                target=[c.target_rc[1], c.target_rc[0]],
                via=[[p[1], p[0]] for p in c.via_rc] or None,
                spacing=cfg.spacing or c.spacing,
            )
        )
    return cases, errors


def _inputs(case: dict, cfg: DictConfig) -> dict:
    """Keyword arguments of ``Pipeline.plan`` for one case (built-in ``phantom:`` / ``arcade:`` images load here).

    A case's mask (its ``"mask"`` file, or a built-in image's ground truth) replaces segmentation unless
    ``use_case_masks=false``.
    """
    image, mask = case["image"], case["mask"]
    if "case" in case and image.split(":", 1)[0] in ("phantom", "arcade"):
        from angionav.planning.cases import load_inputs

        try:
            loaded = load_inputs(case["case"], Path(str(cfg.cases)).parent, cfg.arcade_root)
        except (ValueError, OSError) as exc:
            from angionav.errors import ConfigError

            raise ConfigError(str(exc)) from None
        image, mask = loaded.image, loaded.mask if cfg.use_case_masks else None
        if case["image"].startswith("phantom:"):  # a phantom knows its spacing in mm
            case = {**case, "spacing": case["spacing"] or loaded.spacing}
    elif "case" in case:
        base = Path(str(cfg.cases)).parent
        image = str(base / image)
        mask = None if mask is None else str(base / mask)
    return dict(
        image=image,
        source_xy=case["source"],
        target_xy=case["target"],
        via_xy=case.get("via"),
        mask=mask,
        frame=cfg.frame,
        spacing=case["spacing"],
    )


def run(cfg: DictConfig) -> int:
    """Plan every case of ``cfg``; returns the exit status (0: all planned; 2: any case failed).

    Batch mode goes on past a failed case (a bad line, a user error, or an unexpected exception in one case)
    and ends with ``planned N of M cases; K failed``.
    """
    from angionav.data.io import sniff_format
    from angionav.errors import AngionavError
    from angionav.outputs import write_outputs
    from angionav.pipeline import Pipeline
    from angionav.settings import check_out_dir, validate_plan

    try:
        validate_plan(cfg)
        check_out_dir(cfg.out_dir)
        cases, bad_lines = _cases(cfg)
        if cfg.cases is None:  # a wrong file name should not wait for the models to load
            if cases[0].get("image"):
                sniff_format(cases[0]["image"])
            if cases[0].get("mask"):
                try:
                    sniff_format(cases[0]["mask"])
                except AngionavError as err:
                    raise type(err)(f"mask: {err}") from None
        pipeline = Pipeline.from_config(cfg) if cases else None
    except AngionavError as err:
        fail(str(err))
    for message in bad_lines:
        print(f"error: {' '.join(message.split())}", file=sys.stderr)
    failed = len(bad_lines)
    batch = cfg.cases is not None
    for case in cases:
        try:
            result = pipeline.plan(**_inputs(case, cfg))
            png, js = write_outputs(result, cfg.out_dir, case["name"])
        except AngionavError as err:
            if not batch:
                fail(str(err))
            print(f"error: case {case['label']}: {err}", file=sys.stderr)
            failed += 1
            continue
        except Exception as exc:  # one case's bug must not stop the batch
            if not batch:
                raise
            from angionav.errors import one_line

            print(f"error: case {case['label']}: unexpected {type(exc).__name__}: {one_line(exc)}", file=sys.stderr)
            failed += 1
            continue
        print(f"{case['label']}: {summary(result)} -> {png} {js}")
    if batch:
        total = len(cases) + len(bad_lines)
        print(f"planned {total - failed} of {total} cases; {failed} failed; outputs in {cfg.out_dir}")
    return EXIT_USER_ERROR if failed else 0


def summary(result) -> str:
    """plan.py's line for one planned route: length, nodes, junctions, what an operator should check (junctions
    flagged uncertain or unlikely, stretches off the vessel mask: gap edges and point extensions, with their
    length), the chooser's probability and the time taken."""
    flagged = [c for c in result.crossings if c.uncertain or c.unlikely]
    note = "".join(
        f"; {'uncertain' if c.uncertain else 'unlikely'} {c.kind} at [{c.rc[1]:.0f}, {c.rc[0]:.0f}] "
        f"p={c.probability:.2f}"
        for c in flagged
    )
    if result.off_mask:
        n = len(result.off_mask)
        px = sum(p["length_px"] for p in result.off_mask)
        note += f"; {n} stretch{'' if n == 1 else 'es'} off the vessel mask ({px:.0f} px): check"
    if result.route.choice_probability is not None:
        note += f"; chooser p={result.route.choice_probability:.2f}"
    return (
        f"{result.length:.1f} {result.length_unit}, {len(result.route.nodes)} nodes, "
        f"{len(result.crossings)} junctions{note}, {1000 * result.timings['total']:.0f} ms"
    )


@hydra.main(version_base="1.3", config_path=str(CONF), config_name="plan")
def main(cfg: DictConfig) -> None:
    status = run(cfg)
    if status:
        raise SystemExit(status)


def console() -> None:
    """The console script (and the root script): check the command line's overrides, then run."""
    check_overrides(sys.argv[1:])
    main()


if __name__ == "__main__":
    console()
