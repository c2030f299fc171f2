"""Structured-config schemas of the user-facing settings, and the checks every value passes at the door.

``conf/plan.yaml`` is composed by Hydra and then merged into :class:`PlanSchema` (struct mode): a key the schema
does not have (``foo=1`` or ``+foo=1``, ``+max_point_distance=1``) or a value of the wrong type
(``max_point_distance_px=abc``) is a :class:`~angionav.errors.ConfigError`; :func:`validate_plan` then checks the
ranges (spacing > 0, margins in [0, 0.5], points as two finite numbers, ...). The graph options have one schema,
:class:`GraphSchema`, whose defaults are ``angionav.graph.dataset.DEFAULT_GRAPH_CFG`` (``conf/graph/default.yaml``
repeats them for train.py; a test keeps the two equal). Ablations are checked against the chosen model by
:func:`check_ablations`.
"""

# OmegaConf reads these dataclasses' annotations at run time: it needs typing's Optional/List/Dict.
# ruff: noqa: UP006, UP035, UP045
from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass, field, fields, make_dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional

from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from angionav.data.io import DEFAULT_MAX_PIXELS as DEFAULT_MAX_IMAGE_PIXELS
from angionav.errors import ConfigError, PointError, one_line
from angionav.graph.gaps import GapSettings


@dataclass
class GraphSchema:
    """Graph construction options (``angionav.graph.build_vessel_graph`` and the patch embedder)."""

    closing_shape: str = "disk"
    closing_radius: int = 1
    min_spur_length: float = 10.0
    cluster_max_length: float = 12.0
    skeleton_peel_px: float = 0.0
    patch_sizes: List[int] = field(default_factory=lambda: [32, 64, 96])
    encoder: str = "resnet18"
    spacing: str = "pixels"
    code_version: Optional[str] = None


@dataclass
class PlanGraphSchema:
    """plan.py's graph options: each null key takes the reasoning run's value (or the default)."""

    closing_shape: Optional[str] = None
    closing_radius: Optional[int] = None
    min_spur_length: Optional[float] = None
    cluster_max_length: Optional[float] = None
    skeleton_peel_px: Optional[float] = None
    patch_sizes: Optional[List[int]] = None
    encoder: Optional[str] = None
    spacing: Optional[str] = None
    code_version: Optional[str] = None


@dataclass
class PlannerSchema:
    name: str = "gat_verified"
    options: Dict[str, Any] = field(default_factory=dict)


@dataclass
class PathsSchema:
    """Data roots (``conf/paths/``), relative to the repository root."""

    arcade: Optional[str] = "../shared/data/arcade"
    cimat80: Optional[str] = "../shared/data/cimat_angios80"
    cache: Optional[str] = "data/cache"


# The ``gaps:`` keys of plan.yaml: GapSettings' fields and defaults (GapSettings is frozen; a schema must not be).
GapsSchema = make_dataclass(
    "GapsSchema",
    [
        (f.name, {"bool": bool, "int": int, "float": float}[str(f.type)], field(default=f.default))
        for f in fields(GapSettings)
    ],
)


@dataclass
class PlanSchema:
    """Every key of ``conf/plan.yaml`` with its type (see the comments there for their meaning)."""

    image: Optional[str] = None
    source: Any = None
    target: Any = None
    via: Any = None
    mask: Optional[str] = None
    frame: Optional[int] = None
    spacing: Any = None
    cases: Optional[str] = None
    use_case_masks: bool = True
    arcade_root: Optional[str] = None
    out_dir: str = "outputs/plan"
    segmentation_run: Optional[str] = None
    reasoning_run: Optional[str] = None
    route_run: Optional[str] = None
    patch_weights: Optional[str] = None
    device: str = "cpu"
    threshold: Optional[float] = None
    input_size: Optional[int] = None
    max_point_distance_px: float = 15.0
    uncertain_margin: float = 0.15
    max_image_pixels: int = DEFAULT_MAX_IMAGE_PIXELS
    tile_size: Optional[int] = None
    runtime: str = "torch"
    tta: str = "none"
    gaps: GapsSchema = field(default_factory=GapsSchema)
    planner: PlannerSchema = field(default_factory=PlannerSchema)
    graph: PlanGraphSchema = field(default_factory=PlanGraphSchema)
    paths: PathsSchema = field(default_factory=PathsSchema)


_GRAPH_CHOICES = {
    "closing_shape": ("disk", "square"),
    "encoder": ("resnet18", "segmentation", "none"),
    "spacing": ("pixels", "sample"),
}


def _merge(schema: type, cfg: Any, what: str) -> DictConfig:
    """``cfg`` merged into the structured ``schema``: unknown keys and wrong types raise ConfigError."""
    try:
        raw = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg or {})
        merged = OmegaConf.merge(OmegaConf.structured(schema), raw)
    except OmegaConfBaseException as exc:
        key = getattr(exc, "full_key", None) or ""
        msg = one_line(exc)
        if "Key '" in msg and "not in" in msg:
            valid = ", ".join(f.name for f in schema.__dataclass_fields__.values())
            raise ConfigError(
                f"config: unknown key {what}{'.' if what and key else ''}{key} ({msg}); valid keys: {valid}"
            ) from None
        raise ConfigError(f"config: {what}{'.' if what and key else ''}{key}: {msg}") from None
    return merged


def finite_number(value: Any, name: str) -> float:
    """``value`` as a float: an int or float (not a bool or a string) that is finite."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        raise ConfigError(f"{name} must be a finite number, got {value!r}")
    return float(value)


def check_point(value: Any, name: str) -> tuple[float, float]:
    """``[x, y]``: exactly two finite numbers (``12``, ``'45'`` and ``[4, 'a']`` are errors)."""
    items = list(value) if isinstance(value, (list, tuple, ListConfig)) or hasattr(value, "__array__") else None
    if items is None or len(items) != 2:
        raise PointError(f"{name} must be [x, y] (two numbers, image pixels), got {value!r}")
    try:
        return finite_number(items[0], name), finite_number(items[1], name)
    except ConfigError:
        raise PointError(f"{name} must be [x, y] with two finite numbers, got {list(items)!r}") from None


def check_via(value: Any) -> list:
    """``via``: None or a list of [x, y] points (each checked by ``check_point`` where it is used)."""
    if value is None:
        return []
    items = list(value) if isinstance(value, (list, tuple, ListConfig)) else None
    if items is None or (len(items) == 2 and all(isinstance(v, (int, float, str)) for v in items)):
        raise PointError(f"via must be a list of [x, y] points, e.g. via=[[120,45]], got {value!r}")
    return items


def check_spacing(value: Any, name: str = "spacing") -> tuple[float, float] | None:
    """None, or ``[s_row, s_col]`` mm per pixel: two finite numbers > 0."""
    if value is None:
        return None
    items = list(value) if isinstance(value, (list, tuple, ListConfig)) else None
    if items is None or len(items) != 2:
        raise ConfigError(f"{name} must be [s_row, s_col] in mm per pixel, got {value!r}")
    s = tuple(finite_number(v, name) for v in items)
    if not (s[0] > 0 and s[1] > 0):
        raise ConfigError(f"{name} must be > 0 mm per pixel, got {list(s)}")
    return s


def check_range(
    value: Any,
    name: str,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """A finite number within [low, high] (``*_open``: the bound itself excluded)."""
    v = finite_number(value, name)
    bad_low = low is not None and (v <= low if low_open else v < low)
    bad_high = high is not None and (v >= high if high_open else v > high)
    if bad_low or bad_high:
        lo = "" if low is None else f"{'(' if low_open else '['}{low:g}"
        hi = "" if high is None else f"{high:g}{')' if high_open else ']'}"
        rng = (
            f"{lo}, {hi}"
            if low is not None and high is not None
            else (f"> {low:g}" if low_open else f">= {low:g}")
            if high is None
            else f"<= {high:g}"
        )
        raise ConfigError(f"{name} must be in {rng}, got {v:g}")
    return v


def check_graph(graph: Any, what: str = "graph") -> dict:
    """The given graph options (None values left out: they fall to the run's or the defaults), checked."""
    merged = _merge(PlanGraphSchema, graph or {}, what)
    out = {k: v for k, v in OmegaConf.to_container(merged, resolve=True).items() if v is not None}
    for key, choices in _GRAPH_CHOICES.items():
        if key in out and out[key] not in choices:
            raise ConfigError(f"{what}.{key} must be one of {', '.join(choices)}, got {out[key]!r}")
    if "closing_radius" in out and out["closing_radius"] < 0:
        raise ConfigError(
            f"{what}.closing_radius must be >= 0 px (0 disables the closing), got {out['closing_radius']}"
        )
    for key in ("min_spur_length", "cluster_max_length", "skeleton_peel_px"):
        if key in out:
            check_range(out[key], f"{what}.{key}", 0.0)
    if "patch_sizes" in out and (not out["patch_sizes"] or min(out["patch_sizes"]) < 1):
        raise ConfigError(f"{what}.patch_sizes must be positive sides in px, got {out['patch_sizes']}")
    return out


def check_out_dir(path: str | Path) -> Path:
    """Create ``path`` and check that a file can be written in it."""
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=p, prefix=".write-test-"):
            pass
    except OSError as exc:
        raise ConfigError(f"out_dir {p} is not a writable folder ({exc.strerror or one_line(exc)})") from None
    return p


def validate_plan(cfg: Any) -> DictConfig:
    """``conf/plan.yaml`` as composed, checked: the schema's keys and types, then every value's range.

    Returns:
        the config merged into :class:`PlanSchema` (points and spacing still as given).
    Raises:
        ConfigError / PointError with a one-line message.
    """
    if isinstance(cfg, DictConfig):
        try:
            plain = OmegaConf.to_container(OmegaConf.masked_copy(cfg, [k for k in cfg if k != "hydra"]), resolve=True)
        except OmegaConfBaseException as exc:
            raise ConfigError(f"config: {one_line(exc)}") from None
    else:
        plain = {k: v for k, v in dict(cfg).items() if k != "hydra"}
    s = _merge(PlanSchema, plain, "")
    check_range(s.max_point_distance_px, "max_point_distance_px", 0.0, low_open=True)
    check_range(s.uncertain_margin, "uncertain_margin", 0.0, 0.5)
    if s.threshold is not None:
        check_range(s.threshold, "threshold", 0.0, 1.0, low_open=True, high_open=True)
    if s.input_size is not None and s.input_size < 1:
        raise ConfigError(f"input_size must be a positive side in pixels (or null), got {s.input_size}")
    if s.max_image_pixels < 1:
        raise ConfigError(f"max_image_pixels must be >= 1, got {s.max_image_pixels}")
    check_spacing(s.spacing)
    for name in ("source", "target"):
        if s[name] is not None:
            check_point(s[name], name)
    check_graph(s.graph)
    check_planner_options(s.planner.name, dict(s.planner.options))
    return s


def check_planner_options(name: str, options: dict) -> None:
    """Planner options must be keyword arguments of ``plan_routes`` (those of ``plan_route``), with finite values."""
    import inspect

    from angionav.planning import PLANNERS
    from angionav.planning.planners import plan_routes

    if name not in PLANNERS:
        raise ConfigError(f"unknown planner '{name}'; valid planners: {', '.join(PLANNERS)}")
    valid = set(inspect.signature(plan_routes).parameters) - {
        "graph",
        "source_rc",
        "target_rc",
        "planner",
        "scores",
        "k",
        "ranker",
        "verifier",
        "image",
    }
    for key, value in options.items():
        if key not in valid:
            raise ConfigError(f"unknown planner option planner.options.{key}; valid: {', '.join(sorted(valid))}")
        check_range(value, f"planner.options.{key}", 0.0)


ABLATION_PARAMS = {
    "coordatt": "use_coordatt",
    "simam": "use_simam",
    "se": "use_se",
    "aspp": "use_aspp",
    "aux": "aux",
    "hybrid_loss": None,
}
"""Ablation (``ablations:`` key set by ``conf/ablation/*``) -> the model constructor argument it switches off
(None: a loss setting that applies to every segmentation model)."""
ABLATION_FILES = {
    "coordatt": "no_coordatt",
    "simam": "no_simam",
    "se": "no_se",
    "aspp": "no_aspp",
    "aux": "no_aux",
    "hybrid_loss": "dice_only",
}
"""Ablation key -> its ``conf/ablation/`` choice (what the user types after ``ablation=``)."""


def check_ablations(cfg: Any) -> None:
    """Every ablation chosen must switch a component the chosen model has (``model=unet ablation=no_simam`` fails).

    Raises:
        ConfigError: naming the model and the ablations it supports.
    """
    ablations = dict(cfg.get("ablations") or {})
    if not ablations:
        return
    model = cfg.get("model") or {}
    target = str(model.get("_target_", ""))
    params = _constructor_params(target)
    supported = sorted(a for a, p in ABLATION_PARAMS.items() if p is None or (params is not None and p in params))
    for name in sorted(ablations):
        param = ABLATION_PARAMS.get(name, name)
        if param is not None and (params is None or param not in params):
            offered = ", ".join(ABLATION_FILES.get(a, f"no_{a}") for a in supported) or "none"
            raise ConfigError(
                f"ablation={ABLATION_FILES.get(name, f'no_{name}')} does not apply to "
                f"model={cfg.get('model_name', target)} (it has no '{param}' argument); "
                f"its ablations: {offered}"
            )


def _constructor_params(target: str) -> set[str] | None:
    import importlib
    import inspect

    module, _, attr = target.rpartition(".")
    try:
        return set(inspect.signature(getattr(importlib.import_module(module), attr)).parameters)
    except (ImportError, AttributeError, ValueError, TypeError):
        return None
