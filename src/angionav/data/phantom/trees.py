"""The left and right coronary trees: which vessels, where they leave, how long, at what angle.

Ranges follow typical adult anatomy (left main 5-15 mm, LAD to the apex ~110-140 mm, diagonals and
obtuse marginals 30-70 mm leaving at 30-85 deg, RCA ~100-140 mm along the right AV groove to the crux,
where it splits into the posterior descending and posterolateral branches). All lengths scale with
``length_scale``; ``tortuosity`` scales the sideways wiggle amplitude (mm).
"""

from __future__ import annotations

import numpy as np

from angionav.data.phantom.anatomy import (
    Heart,
    VesselShape,
    branch_dirs,
    sphere_dirs,
    surface_vessel,
    tangent_at,
    wiggle,
)

DENSE = 320  # samples per main-vessel curve before arc-length resampling


def _toward_apex(q0: np.ndarray) -> np.ndarray:
    z = np.array([0.0, 0.0, 1.0])
    return z - (z @ q0) * q0


def _toward_left(q0: np.ndarray) -> np.ndarray:
    phi = np.arctan2(q0[1], q0[0])
    return np.array([-np.sin(phi), np.cos(phi), 0.0])


def _side_branches(
    heart: Heart,
    shapes: list[VesselShape],
    parent: int,
    rng: np.random.Generator,
    prefix: str,
    count: int,
    fractions: list[tuple[float, float]],
    angle_deg: tuple[float, float],
    length_mm: tuple[float, float],
    flow: tuple[float, float],
    towards: str,
    length_scale: float,
    tortuosity: float,
) -> None:
    """Append ``count`` side branches of ``shapes[parent]`` named prefix1, prefix2, ..."""
    par = shapes[parent]
    k = len(par.q)
    for j in range(count):
        lo, hi = fractions[j]
        index = int(np.clip(round(rng.uniform(lo, hi) * (k - 1)), 2, k - 3))
        q0 = par.q[index]
        side = {"apex": _toward_apex, "base": lambda q: -_toward_apex(q), "left": _toward_left}[towards](q0)
        length = rng.uniform(*length_mm) * length_scale
        dirs = branch_dirs(
            q0, tangent_at(par, index), np.deg2rad(rng.uniform(*angle_deg)), side, length, bend=rng.uniform(-0.25, 0.25)
        )
        dirs = wiggle(dirs, rng, 1.2 * tortuosity)
        child = surface_vessel(
            heart, dirs, f"{prefix}{j + 1}", parent, index, flow_fraction=rng.uniform(*flow), length_mm=length
        )
        shapes.append(child)


def _groove_start(heart: Heart, phi: float, lead_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """Surface direction (3,) at the groove and the off-surface ostium point (3,) ``lead_mm`` towards the aorta."""
    q = sphere_dirs(np.array([heart.theta_groove]), np.array([phi]))[0]
    point = heart.surface(q[None])[0][0]
    towards_aorta = heart.aortic_root() - point
    return q, point + lead_mm * towards_aorta / np.linalg.norm(towards_aorta)


def left_tree(
    heart: Heart, rng: np.random.Generator, length_scale: float = 1.0, tortuosity: float = 1.0
) -> list[VesselShape]:
    """Left main -> LAD (diagonals D1..D3) and circumflex LCX (obtuse marginals OM1..OM3)."""
    tg = heart.theta_groove
    phi_b = np.deg2rad(rng.uniform(5.0, 20.0))
    q_b, ostium = _groove_start(heart, phi_b, rng.uniform(6.0, 14.0) * length_scale)
    shapes = [surface_vessel(heart, q_b[None], "LM", None, -1, start=ostium)]
    end = len(shapes[0].q) - 1
    split = rng.uniform(0.5, 0.65)  # LAD's share of the left-main flow

    t = np.linspace(0.0, 1.0, DENSE)
    theta = tg + t * (np.pi * rng.uniform(0.86, 0.96) - tg)
    phi = phi_b + t * np.deg2rad(rng.uniform(-18.0, 6.0))
    lad = wiggle(sphere_dirs(theta, phi), rng, 1.5 * tortuosity)
    shapes.append(surface_vessel(heart, lad, "LAD", 0, end, flow_fraction=split))

    theta = tg + np.deg2rad(rng.uniform(-3.0, 6.0)) * t + np.deg2rad(2.0) * np.sin(np.pi * t)
    phi = phi_b + t * np.deg2rad(rng.uniform(105.0, 165.0))
    lcx = wiggle(sphere_dirs(theta, phi), rng, 1.2 * tortuosity)
    shapes.append(surface_vessel(heart, lcx, "LCX", 0, end, flow_fraction=1.0 - split))

    common = dict(length_scale=length_scale, tortuosity=tortuosity)
    _side_branches(
        heart,
        shapes,
        1,
        rng,
        "D",
        int(rng.integers(2, 4)),
        [(0.1, 0.22), (0.3, 0.45), (0.5, 0.62)],
        (30.0, 60.0),
        (35.0, 70.0),
        (0.18, 0.32),
        "left",
        **common,
    )
    _side_branches(
        heart,
        shapes,
        2,
        rng,
        "OM",
        int(rng.integers(2, 4)),
        [(0.25, 0.4), (0.5, 0.66), (0.75, 0.9)],
        (50.0, 85.0),
        (30.0, 60.0),
        (0.2, 0.35),
        "apex",
        **common,
    )
    return shapes


def right_tree(
    heart: Heart, rng: np.random.Generator, length_scale: float = 1.0, tortuosity: float = 1.0
) -> list[VesselShape]:
    """RCA along the right AV groove (conus, acute marginals AM1..AM3) to the crux, then PDA and PLV."""
    tg = heart.theta_groove
    phi0 = np.deg2rad(rng.uniform(-50.0, -35.0))
    q0, ostium = _groove_start(heart, phi0, rng.uniform(10.0, 18.0) * length_scale)
    t = np.linspace(0.0, 1.0, DENSE)
    phi_crux = np.deg2rad(-180.0 - rng.uniform(-10.0, 15.0))
    theta = tg + np.deg2rad(rng.uniform(-2.0, 5.0)) * t + np.deg2rad(3.0) * np.sin(np.pi * t)
    phi = phi0 + t * (phi_crux - phi0)
    rca = wiggle(sphere_dirs(theta, phi), rng, 1.5 * tortuosity)
    shapes = [surface_vessel(heart, rca, "RCA", None, -1, start=ostium)]
    end = len(shapes[0].q) - 1
    split = rng.uniform(0.5, 0.62)  # PDA's share at the crux

    theta = tg + t * (np.pi * rng.uniform(0.66, 0.82) - tg)
    phi = phi_crux + t * np.deg2rad(rng.uniform(-8.0, 8.0))
    pda = wiggle(sphere_dirs(theta, phi), rng, 1.2 * tortuosity)
    shapes.append(
        surface_vessel(heart, pda, "PDA", 0, end, flow_fraction=split, length_mm=rng.uniform(50.0, 85.0) * length_scale)
    )
    q_crux = shapes[0].q[end]
    plv = branch_dirs(
        q_crux,
        tangent_at(shapes[0], end),
        np.deg2rad(rng.uniform(20.0, 40.0)),
        _toward_apex(q_crux),
        60.0,
        bend=rng.uniform(0.0, 0.3),
    )
    shapes.append(
        surface_vessel(
            heart,
            wiggle(plv, rng, tortuosity),
            "PLV",
            0,
            end,
            flow_fraction=1.0 - split,
            length_mm=rng.uniform(30.0, 55.0) * length_scale,
        )
    )

    common = dict(length_scale=length_scale, tortuosity=tortuosity)
    if rng.random() < 0.6:
        _side_branches(
            heart, shapes, 0, rng, "CB", 1, [(0.1, 0.16)], (60.0, 85.0), (18.0, 32.0), (0.05, 0.09), "base", **common
        )
    _side_branches(
        heart,
        shapes,
        0,
        rng,
        "AM",
        int(rng.integers(1, 4)),
        [(0.3, 0.42), (0.5, 0.64), (0.72, 0.85)],
        (55.0, 85.0),
        (30.0, 60.0),
        (0.1, 0.2),
        "apex",
        **common,
    )
    return shapes
