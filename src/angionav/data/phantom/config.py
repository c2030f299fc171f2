"""Parameters of the synthetic DSA phantom, with defaults for everything.

Hydra passes ``data.phantom`` as plain keyword arguments (lists arrive as lists), so every field
accepts a list where a tuple is the default and :meth:`PhantomConfig.from_dict` is lenient about it.
Angles are degrees, distances millimetres, radii millimetres unless a name says ``_px``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

DIFFICULTIES = {"easy": 0.0, "medium": 0.5, "hard": 1.0}
PHANTOM_SEED_START = {"train": 0, "val": 50_000, "test": 100_000}
"""The one place of the phantom's split seed ranges: split s uses seeds from PHANTOM_SEED_START[s] up to the next
split's start (test: evaluation cases and demos, never trained on). Every module imports it from here."""


@dataclass
class PhantomConfig:
    """Everything :func:`generate_phantom` needs.

    Geometry:
        size: image side in pixels (square images).
        detector_size_mm: side of the detector area that maps onto ``size`` pixels; the field of view
            is fixed in mm, so a smaller ``size`` is the same picture at a coarser pixel pitch.
        source_detector_mm, source_isocentre_mm: cone-beam distances (SID and SOD).
        primary_angle_deg: (min, max) LAO (+) / RAO (-) rotation about the patient's long axis.
        secondary_angle_deg: (min, max) cranial (+) / caudal (-) tilt.
        standard_views: draw the angles from the tree's standard clinical views (RAO caudal, LAO cranial,
            spider, ... see ``projection.STANDARD_VIEWS``) plus a uniform jitter, clipped to the ranges
            above; False: uniform over the ranges.
        view_jitter_deg: the jitter of each angle around a standard view.
        pan_fraction: the table is panned so that the tree's projected bounding-box centre lands within
            this fraction of the image side from the image centre (uniformly, per axis).
    Anatomy:
        trees: which trees may be drawn; one tree per image, chosen by seed (as in ARCADE).
        tree_probabilities: probability of each entry of ``trees`` (None: equal).
        length_scale: multiplies every vessel length (heart size variation is separate).
        tortuosity: amplitude scale of the centreline wiggles (0 = smooth curves).
    Image:
        difficulty: 0 (easy) .. 1 (hard), or one of "easy" / "medium" / "hard" (0, 0.5, 1): sets contrast,
            noise, blur and background clutter together (piecewise-linear between the three presets);
            the explicit fields below, when not None, override it.
        contrast_per_mm: iodine attenuation coefficient mu in 1/mm (Beer-Lambert I = I0 exp(-mu L)).
        noise_poisson, noise_gaussian: Poisson-Gaussian noise, variance = a * I + b^2 (I in [0, 1]).
        blur_sigma_px: Gaussian blur of the detector (pixels at 512, scaled with ``size``).
        background_texture: amplitude of the anatomy texture; vignetting: relative darkening at the corners.
        catheter: draw the guiding catheter up the aorta to the ostium (never part of the mask).
        border_px: dark collimator border width at 512 (scaled with ``size``).
    """

    size: int = 512
    detector_size_mm: float = 170.0
    source_detector_mm: float = 1100.0
    source_isocentre_mm: float = 750.0
    primary_angle_deg: tuple[float, float] = (-40.0, 55.0)
    secondary_angle_deg: tuple[float, float] = (-35.0, 35.0)
    standard_views: bool = True
    view_jitter_deg: float = 10.0
    pan_fraction: float = 0.08
    trees: tuple[str, ...] = ("left", "right")
    tree_probabilities: tuple[float, ...] | None = (0.65, 0.35)
    length_scale: float = 1.0
    tortuosity: float = 1.0
    difficulty: float | str = 0.5
    contrast_per_mm: float | None = None
    noise_poisson: float | None = None
    noise_gaussian: float | None = None
    blur_sigma_px: float | None = None
    background_texture: float | None = None
    vignetting: float = 0.25
    catheter: bool = True
    border_px: int = 6

    def __post_init__(self) -> None:
        self.primary_angle_deg = _pair(self.primary_angle_deg, "primary_angle_deg")
        self.secondary_angle_deg = _pair(self.secondary_angle_deg, "secondary_angle_deg")
        self.trees = tuple(self.trees)
        for tree in self.trees:
            if tree not in ("left", "right"):
                raise ValueError(f"trees: unknown tree {tree!r}; valid names are 'left' and 'right'")
        if not self.trees:
            raise ValueError("trees: give at least one of 'left', 'right'")
        if self.tree_probabilities is not None:
            probs = tuple(float(p) for p in self.tree_probabilities)
            if len(probs) != len(self.trees) and len(probs) == 2 and len(self.trees) == 1:
                # the default (left, right) probabilities with a single tree asked for: use that tree
                probs = (1.0,)
            if len(probs) != len(self.trees) or min(probs) < 0 or sum(probs) <= 0:
                raise ValueError(f"tree_probabilities {probs} must be non-negative, one per tree in {self.trees}")
            self.tree_probabilities = probs
        if isinstance(self.difficulty, str):
            if self.difficulty not in DIFFICULTIES:
                raise ValueError(
                    f"difficulty {self.difficulty!r}: give a number in [0, 1] or one of {sorted(DIFFICULTIES)}"
                )
            self.difficulty = DIFFICULTIES[self.difficulty]
        self.difficulty = float(self.difficulty)
        if not 0.0 <= self.difficulty <= 1.0:
            raise ValueError(f"difficulty must lie in [0, 1], got {self.difficulty}")
        if self.size < 16:
            raise ValueError(f"size must be at least 16 pixels, got {self.size}")
        if not 0 < self.source_isocentre_mm < self.source_detector_mm:
            raise ValueError("need 0 < source_isocentre_mm < source_detector_mm")

    @classmethod
    def from_dict(cls, values: Mapping[str, Any] | None) -> PhantomConfig:
        """Build from plain kwargs (e.g. a Hydra ``DictConfig`` turned into a dict); unknown keys raise."""
        values = dict(values or {})
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown phantom parameters {unknown}; valid ones are {sorted(known)}")
        return cls(**values)

    def image_params(self) -> dict[str, float]:
        """Contrast, noise, blur and texture after applying ``difficulty`` and explicit overrides."""
        presets = {  # at difficulty 0, 0.5 and 1
            "contrast_per_mm": (0.16, 0.11, 0.08),
            "noise_poisson": (2e-4, 6e-4, 1.5e-3),
            "noise_gaussian": (0.006, 0.012, 0.02),
            "blur_sigma_px": (0.6, 0.8, 1.1),
            "background_texture": (0.06, 0.10, 0.15),
        }
        params = {k: float(np.interp(self.difficulty, (0.0, 0.5, 1.0), v)) for k, v in presets.items()}
        for key in params:
            value = getattr(self, key)
            if value is not None:
                params[key] = float(value)
        return params


def as_config(config: PhantomConfig | Mapping[str, Any] | None) -> PhantomConfig:
    """Accept a config, a plain dict of kwargs, or None (defaults)."""
    if config is None:
        return PhantomConfig()
    if isinstance(config, PhantomConfig):
        return config
    return PhantomConfig.from_dict(config)


def _pair(value: Any, name: str) -> tuple[float, float]:
    pair = tuple(float(v) for v in value)
    if len(pair) != 2 or pair[0] > pair[1]:
        raise ValueError(f"{name} must be (min, max) with min <= max, got {value!r}")
    return pair  # type: ignore[return-value]


def _register_schema() -> None:
    """Store PhantomConfig's defaults (``size`` aside: it comes from ``image_size``) in Hydra's ConfigStore as
    ``schema/phantom``: ``conf/data/phantom.yaml`` composes it under ``data.phantom``, so the defaults are written
    only here and ``data.phantom.difficulty=0.8`` works without ``+``. Runs on import of this module."""
    from dataclasses import asdict

    from hydra.core.config_store import ConfigStore

    node = {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(PhantomConfig()).items() if k != "size"}
    ConfigStore.instance().store(group="schema", name="phantom", node=node)


_register_schema()
