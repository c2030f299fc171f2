"""``generate_phantom``: one seeded angiogram of a 3D coronary tree with its complete ground truth."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline

from angionav.data.phantom.anatomy import (
    STEP_MM,
    SURFACE_GAP_MM,
    Heart,
    assign_radii,
    resample,
    sample_heart,
    sphere_dirs,
)
from angionav.data.phantom.config import PhantomConfig, as_config
from angionav.data.phantom.projection import STANDARD_VIEWS, CArm
from angionav.data.phantom.render import Footprint, background, finish_image, tube_footprint
from angionav.data.phantom.trees import left_tree, right_tree
from angionav.data.phantom.truth import bifurcations, find_crossings, true_routes
from angionav.data.phantom.types import PhantomSample, Vessel

ROOT_RADIUS_MM = {"left": (1.7, 2.1), "right": (1.6, 1.95)}
CATHETER_RADIUS_MM = 1.0  # 6 F
CATHETER_CONTRAST = 0.8  # contrast-filled lumen seen through the catheter wall, relative to a vessel


def choose_tree(rng: np.random.Generator, config: PhantomConfig) -> str:
    """Pick the one tree this image shows ("left" or "right")."""
    probs = config.tree_probabilities
    p = None if probs is None else np.asarray(probs, dtype=np.float64) / sum(probs)
    return str(config.trees[int(rng.choice(len(config.trees), p=p))])


def sample_carm(rng: np.random.Generator, tree: str, config: PhantomConfig) -> CArm:
    """The C-arm pose: a jittered standard view of ``tree`` or uniform angles (see PhantomConfig)."""
    (p_lo, p_hi), (s_lo, s_hi) = config.primary_angle_deg, config.secondary_angle_deg
    if config.standard_views:
        views = STANDARD_VIEWS[tree]
        primary, secondary = views[int(rng.integers(len(views)))]
        jitter = rng.uniform(-config.view_jitter_deg, config.view_jitter_deg, size=2)
        primary, secondary = np.clip(primary + jitter[0], p_lo, p_hi), np.clip(secondary + jitter[1], s_lo, s_hi)
    else:
        primary, secondary = rng.uniform(p_lo, p_hi), rng.uniform(s_lo, s_hi)
    return CArm(
        primary_deg=float(primary),
        secondary_deg=float(secondary),
        source_detector_mm=config.source_detector_mm,
        source_isocentre_mm=config.source_isocentre_mm,
        detector_pixel_mm=config.detector_size_mm / config.size,
        size=config.size,
    )


def build_vessels(heart: Heart, tree: str, rng: np.random.Generator, config: PhantomConfig, carm: CArm) -> list[Vessel]:
    """3D tree of ``tree`` on ``heart`` (patient frame, mm), panned into view and projected by ``carm``.

    Panning moves the heart (``heart.centre_mm`` is updated) parallel to the detector so that the
    projected tree's bounding-box centre lands within ``config.pan_fraction`` of the image centre.
    """
    build = left_tree if tree == "left" else right_tree
    shapes = build(heart, rng, config.length_scale, config.tortuosity)
    radii = assign_radii(shapes, rng.uniform(*ROOT_RADIUS_MM[tree]))
    points: list[np.ndarray] = []
    for shape, radius in zip(shapes, radii):
        p = heart.to_patient(shape.surface + shape.normal * (radius + SURFACE_GAP_MM)[:, None])
        if shape.parent is not None:  # a branch starts exactly on its parent's centreline, then eases
            jump = points[shape.parent][shape.branch_index] - p[0]  # onto its own (thinner) surface offset
            p += jump * np.exp(-np.arange(len(p)) * STEP_MM / 2.0)[:, None]
        points.append(p)
    rc_all = carm.project(np.concatenate(points))[0]
    target = (config.size - 1) / 2.0 + config.size * rng.uniform(-config.pan_fraction, config.pan_fraction, 2)
    shift_px = target - (rc_all.min(axis=0) + rc_all.max(axis=0)) / 2.0
    _, col, row = carm.axes
    shift_mm = (shift_px[0] * row + shift_px[1] * col) * carm.isocentre_spacing_mm
    heart.centre_mm = heart.centre_mm + shift_mm
    vessels: list[Vessel] = []
    for vid, (shape, radius, p) in enumerate(zip(shapes, radii, points)):
        p = p + shift_mm
        rc, depth, px_per_mm = carm.project(p)
        vessels.append(
            Vessel(
                id=vid,
                name=shape.name,
                parent=shape.parent,
                branch_index=shape.branch_index,
                points_3d=p,
                radius_mm=radius,
                points_rc=rc,
                radius_px=radius * px_per_mm,
                depth_mm=depth,
            )
        )
    return vessels


def catheter_path(heart: Heart, ostium_mm: np.ndarray) -> np.ndarray:
    """(K, 3) patient-frame centreline of a guiding catheter: descending aorta, arch, ascending aorta, ostium."""
    root = heart.to_patient(heart.aortic_root()[None])[0]
    control = np.stack(
        [
            root + [40.0, 45.0, -160.0],
            root + [40.0, 45.0, 35.0],
            root + [20.0, 25.0, 80.0],
            root + [0.0, 0.0, 45.0],
            root,
            ostium_mm,
        ]
    )
    t = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(control, axis=0), axis=1))])
    spline = CubicSpline(t, control, bc_type="natural")
    return resample(spline(np.linspace(0.0, t[-1], 200)), step_mm=1.0)[0]


@dataclass
class PhantomScene:
    """What :func:`generate_phantom` draws before the detector model: the random stream (``rng``, positioned just
    before ``finish_image``), anatomy, C-arm, projected vessels and footprints, mask and vessel-id maps, and the
    noise-free ``intensity``. ``angionav.sim`` renders its frames from it."""

    rng: np.random.Generator
    cfg: PhantomConfig
    tree: str
    heart: Any
    carm: CArm
    vessels: list[Vessel]
    footprints: list[Footprint | None]
    mask: np.ndarray
    vessel_id: np.ndarray
    intensity: np.ndarray
    params: dict
    scale: float


def phantom_scene(seed: int, config: PhantomConfig | Mapping[str, Any] | None = None) -> PhantomScene:
    """The noise-free part of phantom ``seed``: the same random stream as :func:`generate_phantom`."""
    cfg = as_config(config)
    rng = np.random.default_rng(seed)
    tree = choose_tree(rng, cfg)
    heart = sample_heart(rng)
    carm = sample_carm(rng, tree, cfg)
    vessels = build_vessels(heart, tree, rng, cfg, carm)
    shape = (cfg.size, cfg.size)

    path_mm = np.zeros(shape, np.float32)
    mask = np.zeros(shape, bool)
    nearest = np.full(shape, np.inf, np.float32)
    vessel_id = np.full(shape, -1, np.int16)
    footprints: list[Footprint | None] = []
    for v in vessels:
        fp = tube_footprint(v.points_rc, v.radius_px, shape)
        footprints.append(fp)
        if fp is None:
            continue
        sl = fp.slices()
        path_mm[sl] += fp.chord_px * float(np.mean(v.radius_mm / v.radius_px))
        mask[sl] |= fp.covered
        depth = np.where(fp.covered, v.depth_mm[np.maximum(fp.index, 0)], np.inf).astype(np.float32)
        closer = depth < nearest[sl]
        nearest[sl][closer] = depth[closer]
        vessel_id[sl][closer] = v.id

    params = cfg.image_params()
    if cfg.catheter:
        cath_rc, _, cath_px_per_mm = carm.project(catheter_path(heart, vessels[0].points_3d[0]))
        fp = tube_footprint(cath_rc, CATHETER_RADIUS_MM * cath_px_per_mm, shape)
        if fp is not None:
            path_mm[fp.slices()] += CATHETER_CONTRAST * fp.chord_px / float(np.mean(cath_px_per_mm))

    grid = np.linspace(0.05, np.pi - 0.05, 12)
    theta, phi = np.meshgrid(grid, np.linspace(-np.pi, np.pi, 16))
    outline_rc = carm.project(heart.to_patient(heart.surface(sphere_dirs(theta.ravel(), phi.ravel()))[0]))[0]
    scale = cfg.size / 512.0
    intensity = background(rng, cfg.size, params["background_texture"], outline_rc)
    intensity *= np.exp(-params["contrast_per_mm"] * path_mm)
    return PhantomScene(rng, cfg, tree, heart, carm, vessels, footprints, mask, vessel_id, intensity, params, scale)


def generate_phantom(seed: int, config: PhantomConfig | Mapping[str, Any] | None = None) -> PhantomSample:
    """Generate one phantom angiogram with its full ground truth; the same seed gives identical output.

    Args:
        seed: random seed (any non-negative int).
        config: a :class:`PhantomConfig`, a plain dict of its fields, or None for the defaults.
    Returns:
        PhantomSample with a (size, size) float32 image in [0, 1] (vessels dark), bool mask, int16
        vessel-id map, the projected tree, bifurcations, apparent crossings and true routes.
    """
    sc = phantom_scene(seed, config)
    cfg, rng, carm, vessels, params, scale = sc.cfg, sc.rng, sc.carm, sc.vessels, sc.params, sc.scale
    tree, heart, footprints, mask, vessel_id = sc.tree, sc.heart, sc.footprints, sc.mask, sc.vessel_id
    intensity = sc.intensity
    image = finish_image(
        rng,
        intensity,
        params["blur_sigma_px"] * scale,
        cfg.vignetting,
        params["noise_poisson"],
        params["noise_gaussian"],
        int(round(cfg.border_px * scale)),
    )

    crossings = find_crossings(vessels, footprints)
    spacing = carm.isocentre_spacing_mm
    geometry: dict[str, Any] = {
        **carm.as_dict(),
        "seed": int(seed),
        "tree": tree,
        "difficulty": cfg.difficulty,
        "heart_centre_mm": heart.centre_mm.tolist(),
    }
    return PhantomSample(
        image=image,
        mask=mask,
        vessel_id=vessel_id,
        vessels=vessels,
        bifurcations=bifurcations(vessels),
        crossings=crossings,
        routes=true_routes(vessels, crossings),
        spacing=(spacing, spacing),
        geometry=geometry,
    )
