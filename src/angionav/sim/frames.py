"""Fluoroscopy frames of the wire in the phantom: the same C-arm projection, Beer-Lambert rendering, detector blur
and Poisson-Gaussian noise as the phantom's angiogram, with the radio-opaque wire added and fresh noise per frame.

:func:`phantom_roadmap` rebuilds the phantom's noise-free intensity (``generate_phantom``'s steps with the same
random stream, checked against its image in the tests) so that every frame gets the phantom's own noise model
on top of the vessels (a contrast roadmap), the catheter and the wire.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from angionav.data.phantom.config import PhantomConfig, as_config
from angionav.data.phantom.generate import generate_phantom, phantom_scene
from angionav.data.phantom.projection import CArm
from angionav.data.phantom.render import finish_image, tube_footprint
from angionav.data.phantom.types import PhantomSample, Vessel
from angionav.sim.config import RenderConfig, from_dict


@dataclass
class Roadmap:
    """What stays the same from frame to frame: noise-free intensity and the image model's parameters.

    Attributes:
        intensity: (H, W) float32 background x vessel (and catheter) transmission, before blur and noise.
        carm: the C-arm. params: ``PhantomConfig.image_params()`` (noise, blur, ...).
        vignetting, border_px: as in the phantom; blur_px: detector blur at this size.
        sample: the phantom sample (its ``image`` is the noisy angiogram), None for synthetic trees.
        rng_state: the phantom generator's random state just before its noise (to check the rebuild).
    """

    intensity: np.ndarray
    carm: CArm
    params: dict
    vignetting: float
    border_px: int
    blur_px: float
    sample: PhantomSample | None = None
    rng_state: dict | None = None

    @property
    def size(self) -> int:
        return int(self.intensity.shape[0])

    def finish(self, intensity: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The phantom's detector model (vignetting, border, blur, noise) on ``intensity``."""
        return finish_image(
            rng,
            intensity.astype(np.float32, copy=True),
            self.blur_px,
            self.vignetting,
            self.params["noise_poisson"],
            self.params["noise_gaussian"],
            self.border_px,
        )


def phantom_config(render: RenderConfig | dict | None = None, extra: dict | None = None) -> PhantomConfig:
    """The phantom config frames are rendered with: ``render.size`` and ``render.difficulty``, plus ``extra``."""
    r = from_dict(RenderConfig, render, "render")
    return as_config({"size": r.size, "difficulty": r.difficulty, **dict(extra or {})})


def phantom_roadmap(seed: int, config: PhantomConfig | dict | None = None) -> Roadmap:
    """Rebuild phantom ``seed``'s noise-free intensity (same random stream as ``generate_phantom``)."""
    cfg = as_config(config)
    sample = generate_phantom(seed, cfg)
    sc = phantom_scene(seed, cfg)  # the phantom's own random stream, up to its detector model
    rng, carm, params, scale, intensity = sc.rng, sc.carm, sc.params, sc.scale, sc.intensity
    return Roadmap(
        intensity.astype(np.float32),
        carm,
        params,
        cfg.vignetting,
        int(round(cfg.border_px * scale)),
        params["blur_sigma_px"] * scale,
        sample,
        rng.bit_generator.state,
    )


def synthetic_roadmap(
    vessels: list[Vessel],
    carm: CArm,
    level: float = 0.7,
    contrast_per_mm: float = 0.11,
    noise: tuple[float, float] = (6e-4, 0.012),
    blur_px: float = 0.4,
) -> Roadmap:
    """A flat-background roadmap of a synthetic tree (tests and the two-branch demo tree)."""
    shape = (carm.size, carm.size)
    path_mm = np.zeros(shape, np.float32)
    for v in vessels:
        fp = tube_footprint(v.points_rc, v.radius_px, shape)
        if fp is not None:
            path_mm[fp.slices()] += fp.chord_px * float(np.mean(v.radius_mm / v.radius_px))
    intensity = (level * np.exp(-contrast_per_mm * path_mm)).astype(np.float32)
    params = {"noise_poisson": noise[0], "noise_gaussian": noise[1], "blur_sigma_px": blur_px}
    return Roadmap(intensity, carm, params, 0.0, 0, blur_px)


class FrameRenderer:
    """Renders the wire (a (K, 3) polyline, ostium to tip) into frames of one :class:`Roadmap`.

    The wire is a thin tube (``sim.radius_mm``, rasterised at least ``render.min_radius_px`` thick) with
    transmission ``exp(-wire_attenuation)`` at its centre line, and ``exp(-tip_attenuation)`` over the distal
    ``tip_marker_mm`` (the radio-opaque coil); then the phantom's detector blur and noise.
    """

    def __init__(
        self, roadmap: Roadmap, render: RenderConfig | dict | None = None, wire_radius_mm: float = 0.18, seed: int = 0
    ) -> None:
        self.roadmap, self.cfg = roadmap, from_dict(RenderConfig, render, "render")
        self.wire_radius_mm = float(wire_radius_mm)
        self.rng = np.random.default_rng(seed)

    def wire_transmission(self, wire_3d: np.ndarray) -> np.ndarray:
        """(H, W) float32 transmission of the wire alone (1 away from it)."""
        rm = self.roadmap
        shape = rm.intensity.shape
        out = np.ones(shape, np.float32)
        if len(wire_3d) < 2:
            return out
        rc, _, px_per_mm = rm.carm.project(wire_3d)
        radius = np.maximum(self.wire_radius_mm * px_per_mm, self.cfg.min_radius_px)
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(wire_3d, axis=0), axis=1))])
        split = int(np.searchsorted(arc, arc[-1] - self.cfg.tip_marker_mm))
        pieces = [(slice(0, split + 1), self.cfg.wire_attenuation), (slice(split, None), self.cfg.tip_attenuation)]
        for sl, attenuation in pieces:
            pts, rad = rc[sl], radius[sl]
            if len(pts) < 2 or attenuation <= 0:
                continue
            fp = tube_footprint(pts, rad, shape)
            if fp is None:
                continue
            # chord / diameter is 1 on the centre line: transmission exp(-attenuation) there
            depth = fp.chord_px / (2.0 * float(rad.mean()))
            region = out[fp.slices()]
            np.minimum(region, np.exp(-attenuation * depth).astype(np.float32), out=region)
        return out

    def render(self, wire_3d: np.ndarray) -> np.ndarray:
        """One frame (H, W) float32 in [0, 1]."""
        return self.roadmap.finish(self.roadmap.intensity * self.wire_transmission(wire_3d), self.rng)


def to_uint8(frame: np.ndarray) -> np.ndarray:
    return np.clip(np.round(frame * 255.0), 0, 255).astype(np.uint8)


def save_png_sequence(frames: list[np.ndarray], out_dir: str | Path, prefix: str = "frame") -> list[Path]:
    """Write ``<prefix>_0000.png``, ... (8-bit grey); returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for k, f in enumerate(frames):
        p = out / f"{prefix}_{k:04d}.png"
        Image.fromarray(f if f.dtype == np.uint8 else to_uint8(f)).save(p)
        paths.append(p)
    return paths


def save_gif(
    frames: list[np.ndarray], path: str | Path, frame_rate_hz: float, every: int = 1, size: int | None = None
) -> Path:
    """An animated GIF of ``frames`` (grey or RGB uint8 / float in [0, 1]) at their real speed.

    ``every``: keep every n-th frame (the GIF's frame time grows to match); ``size``: resize to this side.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    images = []
    for f in frames[:: max(1, every)]:
        im = Image.fromarray(f if f.dtype == np.uint8 else to_uint8(f))
        if size is not None and im.size[0] != size:
            im = im.resize((size, size), Image.BILINEAR)
        images.append(im.convert("P", palette=Image.ADAPTIVE, colors=255) if im.mode == "RGB" else im)
    duration = int(round(1000.0 * max(1, every) / frame_rate_hz))
    images[0].save(path, save_all=True, append_images=images[1:], duration=duration, loop=0, optimize=True)
    return path
