"""Runs: training run folders and shipped model folders, found, identified and loaded in one way.

A **run folder** (what ``train.py`` writes, see docs/design.md) holds ``config.yaml`` (the resolved config),
``.hydra/`` (Hydra's composed config and overrides), ``commit.yaml``, ``done.yaml`` once finished,
``checkpoints/{best,last}.ckpt`` and ``csv/version_*/metrics.csv``. A **shipped model folder**
(``models/<name>/``) holds ``model.pt`` (a plain state dict of tensors, fp16 allowed), ``config.yaml`` (the
run's resolved config) and ``README.md`` (the model card); :func:`export_run` writes one from a run.

Everywhere a run is accepted, a run folder, a ``.ckpt`` inside one, a shipped model folder or its ``model.pt``
may be given. Rules kept here and nowhere else:

- config order: ``config.yaml`` (resolved by train.py) first, ``.hydra/config.yaml`` second;
- every file is read with ``torch.load(..., weights_only=True)``: a pickled object in a checkpoint is refused;
- loaded weights are checked to be finite; the run's kind (``task``: segmentation or graph) is checked against
  the kind asked for;
- every failure is a :class:`~angionav.errors.RunError` with a one-line message.

This is a leaf module: it imports only ``angionav.errors`` and third-party libraries; networks are rebuilt from
the run's own config with ``hydra.utils.instantiate``.
"""

from __future__ import annotations

import datetime
import glob
import hashlib
import json
import re
import subprocess
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch
from omegaconf import DictConfig, OmegaConf

from angionav.errors import RunError, one_line

if TYPE_CHECKING:  # lightning and pandas are slow to import; a bad path should fail fast
    import pandas as pd
    from lightning import LightningModule

CONFIG_FILES = ("config.yaml", ".hydra/config.yaml")
"""Where a run's config is looked for, in order: train.py's resolved copy first, Hydra's composed one second."""
MODEL_FILE = "model.pt"
"""The weights file of a shipped model folder."""
KINDS = {"segmentation": "segmentation", "graph": "reasoning", "route_map": "route map"}
"""``cfg.task`` -> what the run is called in messages."""
NOT_IDENTITY = (
    "hydra",
    "seed",
    "run_dir",
    "run_name",
    "ckpt_path",
    "num_threads",
    "logger",
    "overwrite",
    "steps",
    "commit",
    "source_run",
)
"""Top-level keys left out of a run's config hash: where and how it runs, not what it trains (the seed has its
own ``seed<k>`` folder; ``steps``, ``commit``, ``source_run`` are what export_run adds to a shipped config)."""


# --------------------------------------------------------------------------------------------------- identity


def identity_config(cfg: DictConfig | dict) -> dict:
    """The part of a config that makes a run what it is (``NOT_IDENTITY`` keys removed), resolved where possible,
    with ``seed`` set to 0 first (what the seed feeds, e.g. ``data.seed``, is the seed folder's business)."""
    if isinstance(cfg, DictConfig):
        # Seeds get their own seed<k> folder: keys interpolated from it (data.seed) must not change the hash.
        cfg = OmegaConf.create(OmegaConf.to_container(cfg, resolve=False))
        if "seed" in cfg:
            cfg.seed = 0
        out = {}
        for key in cfg:
            if key in NOT_IDENTITY:
                continue
            try:  # each kept node resolves against the whole config (its interpolations may name dropped keys)
                node = cfg._get_node(key)
                out[key] = (
                    OmegaConf.to_container(cfg[key], resolve=True)
                    if OmegaConf.is_config(node)
                    else (cfg[key] if not OmegaConf.is_missing(cfg, key) else "???")
                )
            except Exception:  # an interpolation into the Hydra runtime outside Hydra: hash the text instead
                out[key] = str(OmegaConf.to_container(cfg, resolve=False).get(key))
        return out
    return {k: v for k, v in cfg.items() if k not in NOT_IDENTITY}


def config_hash(cfg: DictConfig | dict, length: int = 8) -> str:
    """Short sha256 of the identity part of a resolved config (stable across key order)."""
    text = json.dumps(identity_config(cfg), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:length]


def _flatten(node: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(node, dict):
        out: dict[str, Any] = {}
        for k, v in node.items():
            out.update(_flatten(v, f"{prefix}{k}."))
        return out or {prefix[:-1]: {}}
    return {prefix[:-1]: node}


def config_diff(a: DictConfig | dict, b: DictConfig | dict) -> list[str]:
    """Dotted keys whose values differ between two configs' identity parts (missing on one side included)."""
    fa, fb = _flatten(identity_config(a)), _flatten(identity_config(b))
    fa["seed"], fb["seed"] = a.get("seed"), b.get("seed")
    return sorted(k for k in fa.keys() | fb.keys() if fa.get(k, "<missing>") != fb.get(k, "<missing>"))


def git_commit(repo_dir: str | Path | None = None) -> str:
    """Short commit hash of the code's git HEAD, ``+dirty`` when tracked files changed; "unknown" outside git.

    ``repo_dir`` defaults to this package's folder (the code that runs, wherever the working directory is).
    """
    where = Path(repo_dir) if repo_dir is not None else Path(__file__).resolve().parent

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", *args], cwd=where, capture_output=True, text=True, check=True, timeout=10
        ).stdout.strip()

    try:
        commit = git("rev-parse", "--short", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return commit + ("+dirty" if dirty else "")


# ------------------------------------------------------------------------------------------------ finding runs


def config_path(run_dir: str | Path) -> Path | None:
    """The run's config file (``CONFIG_FILES`` order), or None when ``run_dir`` holds none."""
    for name in CONFIG_FILES:
        if (Path(run_dir) / name).is_file():
            return Path(run_dir) / name
    return None


def is_run_dir(path: str | Path) -> bool:
    """A run folder (a saved config and ``checkpoints/``) or a shipped model folder (config and ``model.pt``)."""
    path = Path(path)
    return (
        path.is_dir()
        and config_path(path) is not None
        and ((path / "checkpoints").is_dir() or (path / MODEL_FILE).is_file())
    )


def _natural_key(path: Path) -> list:
    # Sweep subfolders 2, 10 sort as numbers, not as text.
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", str(path))]


def _runs_below(root: Path) -> list[Path]:
    if is_run_dir(root):
        return [root]
    if not root.is_dir():
        return []
    found: list[Path] = []
    for child in sorted(root.iterdir(), key=_natural_key):
        if child.is_dir() and not child.name.startswith("."):
            found.extend(_runs_below(child))
    return found


def find_runs(paths: str | Path | Sequence[str | Path]) -> list[Path]:
    """Run folders named by ``paths``: run or model folders, globs, or folders (sweeps) holding runs.

    A folder that is not itself a run is searched recursively (a Hydra multirun's subfolders). Order: as given,
    each folder's runs in natural order; duplicates dropped. Raises ``RunError`` for a path that matches
    nothing or when no run is found at all.
    """
    if isinstance(paths, (str, Path)):
        paths = [paths]
    runs: list[Path] = []
    for entry in paths:
        text = str(entry)
        if glob.has_magic(text):
            matches = [Path(m) for m in sorted(glob.glob(text), key=lambda m: _natural_key(Path(m)))]
            if not matches:
                raise RunError(f"no path matches the glob '{text}'")
        else:
            if not Path(text).exists():
                raise RunError(f"no such run directory: {text}")
            matches = [Path(text)]
        for match in matches:
            runs.extend(r for r in _runs_below(match) if r not in runs)
    if not runs:
        raise RunError(f"no run directories (a config.yaml and checkpoints/) found in: {', '.join(map(str, paths))}")
    return runs


def load_config(run_dir: str | Path) -> DictConfig:
    """The run's saved config (``CONFIG_FILES`` order), resolved."""
    run_dir = Path(run_dir)
    path = config_path(run_dir)
    if path is None:
        raise RunError(f"{run_dir} has no config.yaml or .hydra/config.yaml: not a training run directory")
    try:
        cfg = OmegaConf.load(path)
        if not isinstance(cfg, DictConfig):
            raise ValueError("not a mapping")
        OmegaConf.resolve(cfg)
    except Exception as err:  # yaml and omegaconf raise several types
        raise RunError(f"cannot read {path}: {one_line(err)}") from None
    return cfg


def read_overrides(run_dir: str | Path) -> dict[str, str]:
    """The command-line overrides of the run (``.hydra/overrides.yaml``) as {key: value text}; {} if none."""
    path = Path(run_dir) / ".hydra" / "overrides.yaml"
    if not path.is_file():
        return {}
    overrides = {}
    for item in OmegaConf.to_container(OmegaConf.load(path)) or []:
        key, _, value = str(item).partition("=")
        overrides[key] = value
    return overrides


def checkpoint_path(run_dir: str | Path, checkpoint: str = "best") -> Path:
    """The weights file of a run: ``checkpoints/<checkpoint>.ckpt`` (``best`` or ``last``), a file path as
    given, or a shipped folder's ``model.pt``."""
    candidate = Path(checkpoint)
    if candidate.suffix in (".ckpt", ".pt"):
        path = candidate
    elif (Path(run_dir) / MODEL_FILE).is_file() and not (Path(run_dir) / "checkpoints").is_dir():
        path = Path(run_dir) / MODEL_FILE
    else:
        path = Path(run_dir) / "checkpoints" / f"{checkpoint}.ckpt"
    if not path.is_file():
        raise RunError(f"checkpoint not found: {path}")
    return path


def logged_metrics(run_dir: str | Path) -> pd.DataFrame:
    """The run's CSV-logger metrics, one row per logging step (a resumed run's ``csv/version_*`` concatenated)."""
    import pandas as pd

    versions = sorted((Path(run_dir) / "csv").glob("version_*/metrics.csv"), key=_natural_key)
    if not versions:
        raise RunError(f"{run_dir} has no csv/version_*/metrics.csv")
    return pd.concat([pd.read_csv(v) for v in versions], ignore_index=True)


# ----------------------------------------------------------------------------------------------------- loading


def load_weights_file(path: str | Path) -> dict:
    """``torch.load(path, weights_only=True)`` with every failure (a pickled object included) as one line."""
    path = Path(path)
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # UnpicklingError for a crafted file, RuntimeError/EOFError for a damaged one
        text, full = one_line(exc), str(exc).lower()
        if "unsupported global" in full or "unsupported class" in full:
            raise RunError(
                f"checkpoint {path} holds pickled objects other than weights and is refused "
                "(only weights_only=True files are loaded)"
            ) from None
        raise RunError(f"checkpoint {path} is corrupt or not a PyTorch checkpoint ({text})") from None


def check_finite(state: dict[str, torch.Tensor], source: str | Path) -> None:
    """Raise ``RunError`` naming the first tensor of ``state`` that holds NaN or Inf."""
    for name, value in state.items():
        if isinstance(value, torch.Tensor) and value.is_floating_point() and not torch.isfinite(value).all():
            raise RunError(
                f"checkpoint {source} has NaN or Inf weights ({name}): the run diverged; use another "
                "checkpoint or retrain"
            )


@dataclass(frozen=True)
class Run:
    """One trained model: a run folder (with one of its checkpoints) or a shipped model folder.

    Attributes:
        dir: the run or model folder. weights: its ``.ckpt`` or ``model.pt``. config: its resolved config.
    """

    dir: Path
    weights: Path
    config: DictConfig

    @property
    def shipped(self) -> bool:
        """True for a shipped model folder (``model.pt``), False for a training run's checkpoint."""
        return self.weights.suffix == ".pt"

    @property
    def task(self) -> str:
        """``segmentation`` or ``graph`` (the ``task`` of its config; an old config without one: from its module)."""
        task = self.config.get("task")
        if task:
            return str(task)
        target = str(OmegaConf.select(self.config, "module._target_", default="") or "")
        return "graph" if "reasoning" in target else "segmentation"

    @property
    def kind(self) -> str:
        """``segmentation`` or ``reasoning``."""
        return KINDS.get(self.task, self.task)

    @property
    def config_hash(self) -> str:
        return config_hash(self.config)

    @property
    def id(self) -> str:
        """A short name for tables: the folder path below ``runs/`` or ``models/`` (``:last`` for last.ckpt)."""
        parts = self.dir.resolve().parts
        for anchor in ("runs", "models"):
            if anchor in parts:
                parts = parts[len(parts) - parts[::-1].index(anchor) - (anchor == "models") :]
                break
        else:
            parts = parts[-3:]
        name = "/".join(parts)
        return name + (":last" if self.weights.name == "last.ckpt" else "")

    @property
    def commit(self) -> str:
        """The training code's commit (``commit.yaml``, or a shipped model's ``commit`` in its config)."""
        f = self.dir / "commit.yaml"
        if f.is_file():
            return str(OmegaConf.load(f).get("commit", "unknown"))
        return str(self.config.get("commit", "unknown"))

    def state_dict(self, prefix: str | None = "net.") -> dict[str, torch.Tensor]:
        """The network's weights as float32 tensors, checked finite.

        A ``.ckpt``'s Lightning ``state_dict`` keeps only the ``prefix`` entries (prefix removed) when it has
        any; ``prefix=None`` keeps the whole module's. A ``model.pt`` is the network's state dict itself.
        """
        blob = load_weights_file(self.weights)
        state = blob.get("state_dict", blob) if isinstance(blob, dict) else None
        if not isinstance(state, dict) or not state or not all(isinstance(v, torch.Tensor) for v in state.values()):
            raise RunError(f"checkpoint {self.weights} holds no model weights (state_dict)")
        if prefix and any(k.startswith(prefix) for k in state):
            state = {k[len(prefix) :]: v for k, v in state.items() if k.startswith(prefix)}
        check_finite(state, self.weights)
        return {k: v.float() if v.is_floating_point() else v for k, v in state.items()}

    def step(self) -> int | None:
        """The checkpoint's ``global_step`` (a shipped model: its config's ``steps``), or None."""
        if self.shipped:
            return self.config.get("steps")
        blob = load_weights_file(self.weights)
        return blob.get("global_step") if isinstance(blob, dict) else None

    def network(self, device: torch.device | str = "cpu") -> torch.nn.Module:
        """``cfg.model`` rebuilt and loaded with the trained weights, in eval mode on ``device``."""
        from hydra.utils import instantiate

        if "model" not in self.config:
            raise RunError(f"saved config of {self.dir} has no 'model' section")
        state = self.state_dict()
        try:
            net = instantiate(self.config.model)
        except Exception as exc:
            raise RunError(f"cannot rebuild the model of {self.dir} from its config ({one_line(exc)})") from None
        _load_into(net, state, self.weights)
        return net.to(device).eval()

    def module(self) -> LightningModule:
        """The run's LightningModule rebuilt from its config with the trained weights (CPU, eval mode)."""
        state = self.state_dict(prefix=None if not self.shipped else "net.")  # checked before anything is built
        try:
            module = build_module(self.config)
        except Exception as exc:
            raise RunError(f"cannot rebuild the module of {self.dir} from its config ({one_line(exc)})") from None
        _load_into(module.net if self.shipped else module, state, self.weights)
        return module.eval()


def _load_into(net: torch.nn.Module, state: dict, source: Path) -> None:
    try:
        net.load_state_dict(state)
    except RuntimeError as exc:
        raise RunError(f"checkpoint {source} does not fit the model in its config ({one_line(exc)})") from None


def build_module(cfg: DictConfig) -> LightningModule:
    """The run's LightningModule around a freshly built (untrained) ``cfg.model``, as train.py builds it."""
    from hydra.utils import instantiate

    net = instantiate(cfg.model)
    scheduler = instantiate(cfg.scheduler) if cfg.get("scheduler") else None
    return instantiate(cfg.module, net=net, optimizer=instantiate(cfg.optimizer), scheduler=scheduler)


CHECKOUT = Path(__file__).resolve().parents[2]
"""The source checkout this package runs from (``src/angionav/runs.py`` -> the clone), when it is one."""


def in_checkout(p: Path) -> Path:
    """``p``, or for a relative path missing here that the source checkout has (its shipped ``models/...``, when
    the package runs from a clone, as ``make setup``'s editable install does), that path in the checkout: so
    ``python <clone>/plan.py`` finds its default models from any folder."""
    if p.is_absolute() or p.exists() or not (CHECKOUT / "pyproject.toml").is_file():
        return p
    alt = CHECKOUT / p
    return alt if alt.exists() else p


def open_run(path: str | Path, kind: str | None = None, checkpoint: str = "best", role: str | None = None) -> Run:
    """The :class:`Run` of a run folder, a ``.ckpt`` in one, a shipped model folder or its ``model.pt``.

    Args:
        kind: ``segmentation`` or ``reasoning`` (``graph``): refuse a run of the other kind.
        checkpoint: ``best`` or ``last`` for a run folder (``best`` falls back to ``last`` when absent).
        role: how the caller names the argument in messages (e.g. ``segmentation_run``).
    """
    p = in_checkout(Path(path))
    if not p.exists():
        hint = "train one with train.py, or run python -m angionav.demo"
        if not p.is_absolute():
            hint = f"relative to {Path.cwd()}; from another folder give the path to a clone's {p}, or {hint}"
        raise RunError(f"checkpoint not found: {p} ({hint})")
    if p.is_dir():
        run_dir = p
        if (p / MODEL_FILE).is_file() and not (p / "checkpoints").is_dir():
            weights = p / MODEL_FILE
        else:
            order = (checkpoint, "last") if checkpoint == "best" else (checkpoint,)
            weights = next(
                (p / "checkpoints" / f"{c}.ckpt" for c in order if (p / "checkpoints" / f"{c}.ckpt").is_file()), None
            )
            if weights is None:
                raise RunError(
                    f"run directory {p} has no checkpoints/{checkpoint}.ckpt"
                    + (" or checkpoints/last.ckpt" if checkpoint == "best" else "")
                    + f" nor {MODEL_FILE}"
                )
    else:
        weights, run_dir = p, p.parent.parent if p.parent.name == "checkpoints" else p.parent
    if config_path(run_dir) is None:
        raise RunError(f"no saved config (config.yaml or .hydra/config.yaml) in run directory {run_dir}")
    run = Run(run_dir, weights, load_config(run_dir))
    if kind is not None:
        wanted = KINDS.get(kind, kind)
        if run.kind != wanted:
            other = "segmentation_run" if run.kind == "segmentation" else "reasoning_run"
            raise RunError(
                f"{role or 'the run'} {p} is a {run.kind} run (task={run.task}), not a {wanted} run: give it as {other}"
            )
    return run


# ------------------------------------------------------------------------------------------------- shipping

CARD = """# {name}

{kind} model exported from the training run `{run_id}` with `angionav.runs.export_run`.

| fact | value |
|---|---|
| task | {task} |
| model | {model} |
| data | {data} |
| split | train on `{train_split}`, validated on `{val_split}` |
| steps | {steps} |
| training commit | {commit} |
| config hash | {hash} |
| exported | {date} |
| weights | `model.pt`: fp16 state dict of the network (no optimizer state), {size_mb:.2f} MB |

## Command

```
{command}
```

The resolved config is `config.yaml` (same schema as a run folder's `config.yaml`).

## Validation metrics (last logged values of the run)

{metrics}

## Licence and attribution

{licence}
"""

LICENCES = {
    "arcade": "Trained on ARCADE (Popov et al., 2024), licensed CC BY 4.0: attribute the ARCADE dataset when you "
    "use or redistribute this model.",
    "phantom": "Trained on the built-in procedural phantom only (no third-party data).",
}


def _val_metrics(run_dir: Path) -> dict[str, float]:
    try:
        frame = logged_metrics(run_dir)
    except RunError:
        return {}
    out = {}
    for col in frame.columns:
        if col.startswith("val/"):
            values = frame[col].dropna()
            if len(values):
                out[col] = float(values.iloc[-1])
    return out


_FP16_MAX = float(torch.finfo(torch.float16).max)


def _compact(v: torch.Tensor) -> torch.Tensor:
    """fp16 for a floating tensor whose values fit fp16's range, else as it is (a BatchNorm running variance can
    exceed 65504 and would become inf)."""
    if v.is_floating_point() and (v.numel() == 0 or float(v.abs().max()) < _FP16_MAX):
        return v.half().contiguous()
    return v.contiguous()


def export_run(
    run_dir: str | Path,
    out_dir: str | Path,
    name: str | None = None,
    checkpoint: str = "best",
    command: str | None = None,
    extra_card: str = "",
    onnx: bool = False,
) -> Path:
    """Write a shipped model folder: ``model.pt`` (fp16 network weights; a tensor beyond fp16's range stays fp32),
    ``config.yaml``, ``README.md``, and with
    ``onnx`` (segmentation) ``model.onnx``: the same fp16 weights as fp32 ONNX, for ``runtime=onnxruntime``.

    The card is filled with facts from the run (data, split, steps, commit, config hash, last val metrics of
    its metrics csv, the command from ``.hydra/overrides.yaml`` unless ``command`` is given); returns ``out_dir``.
    """
    run = open_run(run_dir, checkpoint=checkpoint)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    state = {k: _compact(v) for k, v in run.state_dict().items()}
    torch.save(state, out / MODEL_FILE)
    steps = run.step()
    cfg = OmegaConf.create(OmegaConf.to_container(run.config, resolve=True))
    cfg.steps, cfg.commit, cfg.source_run = steps, run.commit, run.id
    if onnx and run.kind != "segmentation":
        raise RunError(f"--onnx exports segmentation networks; {run.dir} is a {run.kind} run")
    OmegaConf.save(cfg, out / "config.yaml")
    if onnx:  # from the shipped fp16 weights, so that both runtimes run the same numbers
        from angionav.onnx_runtime import ONNX_FILE, export_onnx, weights_digest

        size = int(OmegaConf.select(cfg, "data.image_size", default=None) or 512)
        export_onnx(
            open_run(out, kind="segmentation").network(), out / ONNX_FILE, size, weights_digest(out / MODEL_FILE)
        )
    if command is None:
        overrides = [f"{k}={v}" if v else k for k, v in read_overrides(run.dir).items()]
        command = " ".join(["python train.py", *overrides])
    metrics = _val_metrics(run.dir)
    table = (
        "\n".join(["| metric | value |", "|---|---|", *(f"| {k} | {v:.4f} |" for k, v in metrics.items())])
        if metrics
        else "(the run has no metrics csv)"
    )
    source = str(OmegaConf.select(run.config, "data.source", default="") or "unknown")
    card = CARD.format(
        name=name or out.name,
        kind=run.kind.capitalize(),
        run_id=run.id,
        task=run.task,
        model=run.config.get("model_name") or OmegaConf.select(run.config, "model._target_", default="?"),
        data=source,
        train_split=OmegaConf.select(run.config, "data.train_split", default="train"),
        val_split=OmegaConf.select(run.config, "data.val_split", default="val"),
        steps=steps,
        commit=run.commit,
        hash=run.config_hash,
        date=datetime.date.today().isoformat(),
        size_mb=(out / MODEL_FILE).stat().st_size / 2**20,
        command=command,
        metrics=table,
        licence=LICENCES.get(source.split("_")[0], "See the data's own licence."),
    )
    (out / "README.md").write_text(card + (f"\n{extra_card}\n" if extra_card else ""))
    return out


def load_run(path: str | Path, checkpoint: str = "best", kind: str | None = None) -> tuple[DictConfig, LightningModule]:
    """(config, LightningModule with the trained weights) of a run folder or shipped model (``open_run``)."""
    run = open_run(path, kind=kind, checkpoint=checkpoint)
    return run.config, run.module()


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m angionav.runs export RUN models/NAME [--checkpoint best] [--command "..."] [--onnx]``."""
    import argparse
    import sys

    parser = argparse.ArgumentParser(prog="python -m angionav.runs", description="Export a run as a shipped model.")
    sub = parser.add_subparsers(dest="verb", required=True)
    export = sub.add_parser("export", help="write model.pt (fp16), config.yaml and README.md from a run")
    export.add_argument("run")
    export.add_argument("out_dir")
    export.add_argument("--checkpoint", default="best")
    export.add_argument("--command", default=None)
    export.add_argument("--onnx", action="store_true", help="segmentation: also write model.onnx (runtime=onnxruntime)")
    args = parser.parse_args(argv)
    try:
        out = export_run(args.run, args.out_dir, checkpoint=args.checkpoint, command=args.command, onnx=args.onnx)
    except RunError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"wrote {out / MODEL_FILE}, {out / 'config.yaml'}, {out / 'README.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
