"""3D coronary trees on a heart-like surface.

The heart is an egg-shaped ellipsoid. Directions on it are unit vectors ``q`` of a heart frame
(x: anterior face, y: the patient's left side, z: base -> apex); polar angle ``theta`` is 0 at the
base and pi at the apex, azimuth ``phi`` is 0 at the anterior interventricular groove (LAD), +90 deg
on the left ventricle's lateral wall, 180 deg at the crux (posterior groove) and -90 deg over the
right ventricle. The atrioventricular groove is the ring ``theta = theta_groove``. Main vessels follow
the grooves; side branches leave along surface great circles at a sampled branching angle. Every
centreline is resampled at ``STEP_MM``; radii taper along a vessel and split by Murray's law.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STEP_MM = 0.5
SURFACE_GAP_MM = 0.3  # epicardial fat between the muscle surface and the vessel wall


@dataclass
class Heart:
    """Egg-shaped ellipsoid placed in the patient frame.

    Attributes:
        semi_axes_mm: (3,) semi-axes along the heart frame's x, y, z.
        apex_taper: the cross-section shrinks by this fraction from base (z=-1) to apex (z=+1).
        rotation: (3, 3) columns are the heart-frame axes in patient coordinates.
        centre_mm: (3,) heart centre in the patient frame.
        theta_groove: polar angle of the atrioventricular groove in radians.
    """

    semi_axes_mm: np.ndarray
    apex_taper: float
    rotation: np.ndarray
    centre_mm: np.ndarray
    theta_groove: float

    def surface(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Surface points (N, 3) mm and outward unit normals (N, 3), heart frame, for directions (N, 3)."""
        q = q / np.linalg.norm(q, axis=1, keepdims=True)
        taper = 1.0 - 0.5 * self.apex_taper * (1.0 + q[:, 2:3])
        scale = np.concatenate([taper, taper, np.ones_like(taper)], axis=1) * self.semi_axes_mm
        points = q * scale
        normal = points / scale**2  # gradient of the (locally) ellipsoidal implicit function
        return points, normal / np.linalg.norm(normal, axis=1, keepdims=True)

    def to_patient(self, points: np.ndarray) -> np.ndarray:
        """Heart-frame mm (N, 3) -> patient-frame mm (N, 3)."""
        return points @ self.rotation.T + self.centre_mm

    def aortic_root(self) -> np.ndarray:
        """(3,) heart-frame centre of the aortic root, above the base and slightly to the right."""
        a, b, c = self.semi_axes_mm
        return np.array([0.25 * a, -0.2 * b, -1.05 * c])


@dataclass
class VesselShape:
    """A vessel's centreline before radii are known (heart frame).

    ``surface`` points plus ``normal`` * (radius + gap) give the centreline; on the off-surface lead of a
    root vessel (left main, proximal RCA) the normal fades from full length at the groove to 0 at the ostium. ``flow_fraction`` is the share of the parent's flow at the
    branch point (Murray: r_child^3 = flow_fraction * r_parent^3).
    """

    name: str
    parent: int | None
    branch_index: int
    q: np.ndarray
    surface: np.ndarray
    normal: np.ndarray
    flow_fraction: float = 1.0


def sample_heart(rng: np.random.Generator) -> Heart:
    """A randomised heart centred at the isocentre: size, shape, orientation (apex left, anterior, inferior)."""
    semi = np.array([42.0, 46.0, 58.0]) * rng.uniform(0.9, 1.1) * rng.uniform(0.95, 1.05, size=3)
    apex = np.array([0.6, -0.5, -0.6]) + rng.normal(0.0, 0.06, size=3)
    apex /= np.linalg.norm(apex)
    # the septum is seen edge-on in LAO 45: the LAD face is the LAO ray's part orthogonal to the long axis
    lao = np.array([np.sqrt(0.5), -np.sqrt(0.5), 0.0])
    x = lao - (lao @ apex) * apex
    x /= np.linalg.norm(x)
    roll = np.deg2rad(rng.uniform(-12.0, 12.0))
    y0 = np.cross(apex, x)
    if y0[0] < 0:  # make +phi point to the patient's left whatever the cross product's handedness
        y0 = -y0
    x, y = np.cos(roll) * x + np.sin(roll) * y0, -np.sin(roll) * x + np.cos(roll) * y0
    return Heart(
        semi_axes_mm=semi,
        apex_taper=rng.uniform(0.2, 0.35),
        rotation=np.stack([x, y, apex], axis=1),
        centre_mm=np.zeros(3),
        theta_groove=np.deg2rad(rng.uniform(55.0, 65.0)),
    )


def sphere_dirs(theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Unit heart-frame directions (N, 3) from polar angle and azimuth in radians."""
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), -np.cos(theta)], axis=1)


def wiggle(q: np.ndarray, rng: np.random.Generator, amplitude_mm: float, radius_mm: float = 45.0) -> np.ndarray:
    """Tortuosity: displace unit directions (N, 3) sideways (along the surface binormal) by a sum of sines."""
    n = len(q)
    if n < 3 or amplitude_mm <= 0:
        return q
    tangent = np.gradient(q, axis=0)
    side = np.cross(q, tangent)
    side /= np.linalg.norm(side, axis=1, keepdims=True) + 1e-12
    t = np.linspace(0.0, 1.0, n)
    length = np.linalg.norm(np.diff(q, axis=0), axis=1).sum() * radius_mm
    offset = np.zeros(n)
    for _ in range(3):
        wavelength = rng.uniform(12.0, 40.0)
        offset += rng.uniform(0.3, 1.0) * np.sin(2 * np.pi * t * length / wavelength + rng.uniform(0, 2 * np.pi))
    ramp = 1.0 - np.exp(-((t * length / 6.0) ** 2))  # zero offset and slope at the origin: keeps the branch angle
    offset *= amplitude_mm / radius_mm * ramp
    out = q + offset[:, None] * side
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def resample(
    points: np.ndarray, *extra: np.ndarray, length_mm: float | None = None, step_mm: float = STEP_MM
) -> list[np.ndarray]:
    """Resample a dense polyline (N, 3) and per-point arrays at uniform arc length, optionally truncated."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    total = s[-1] if length_mm is None else min(length_mm, s[-1])
    new_s = np.arange(0.0, total + 1e-9, step_mm)
    return [np.stack([np.interp(new_s, s, arr[:, j]) for j in range(arr.shape[1])], axis=1) for arr in (points, *extra)]


def surface_vessel(
    heart: Heart,
    q_dense: np.ndarray,
    name: str,
    parent: int | None,
    branch_index: int,
    flow_fraction: float = 1.0,
    length_mm: float | None = None,
    start: np.ndarray | None = None,
) -> VesselShape:
    """A vessel lying on the surface along the dense directions ``q_dense`` (N, 3).

    ``start`` (3,), when given, is an off-surface heart-frame point joined to the first surface point by a
    straight segment (the proximal part of a root vessel, from the aortic sinus to the groove).
    """
    surf, normal = heart.surface(q_dense)
    if start is not None:
        lead = np.linspace(start, surf[0], 24, endpoint=False)
        lead_q = lead / np.linalg.norm(lead, axis=1, keepdims=True)
        surf = np.concatenate([lead, surf])
        ramp = np.linspace(0.0, 1.0, len(lead), endpoint=False)[:, None]  # off-surface: no offset at the ostium
        normal = np.concatenate([ramp * normal[:1], normal])
        q_dense = np.concatenate([lead_q, q_dense])
    surf, normal, q = resample(surf, normal, q_dense, length_mm=length_mm)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return VesselShape(name, parent, branch_index, q, surf, normal, flow_fraction)


def branch_dirs(
    q0: np.ndarray,
    parent_tangent: np.ndarray,
    angle_rad: float,
    towards: np.ndarray,
    length_mm: float,
    bend: float = 0.0,
    n: int = 160,
) -> np.ndarray:
    """Dense unit directions (n, 3) of a great circle leaving ``q0`` at ``angle_rad`` from the parent.

    The heading is the parent's tangent rotated about the surface normal by ``angle_rad``, to the side of
    the tangent-plane vector ``towards``; ``bend`` curves the path (radians of heading change per radian).
    """
    q0 = q0 / np.linalg.norm(q0)
    t0 = parent_tangent - (parent_tangent @ q0) * q0
    t0 /= np.linalg.norm(t0)
    side = np.cross(q0, t0)
    if side @ towards < 0:
        side = -side
    heading = np.cos(angle_rad) * t0 + np.sin(angle_rad) * side
    span = min(1.4 * length_mm / 35.0, 0.95 * np.pi)
    s = np.linspace(0.0, span, n)
    lateral = np.cross(q0, heading)
    if lateral @ towards < 0:
        lateral = -lateral
    q = np.cos(s)[:, None] * q0 + np.sin(s)[:, None] * heading + (bend * s**2)[:, None] * lateral
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def tangent_at(shape: VesselShape, index: int) -> np.ndarray:
    """(3,) unit tangent of a vessel's direction curve at a point index."""
    lo, hi = max(index - 2, 0), min(index + 2, len(shape.q) - 1)
    t = shape.q[hi] - shape.q[lo]
    return t / (np.linalg.norm(t) + 1e-12)


def assign_radii(shapes: list[VesselShape], root_radius_mm: float, taper_length_mm: float = 300.0) -> list[np.ndarray]:
    """Radii (K,) per vessel in mm: exponential taper along each vessel, Murray split at every branch.

    At a side branch leaving at index b, ``r[b+1]^3 = r[b]^3 - r_child^3`` exactly; children that leave
    at a vessel's last point (the left-main and distal-RCA bifurcations) share ``r[-1]^3`` between them.
    Parents must come before children in ``shapes``.
    """
    radii: list[np.ndarray] = []
    taper = np.exp(-STEP_MM / taper_length_mm)
    for i, shape in enumerate(shapes):
        k = len(shape.q)
        if shape.parent is None:
            start = root_radius_mm
        else:
            start = radii[shape.parent][shape.branch_index] * shape.flow_fraction ** (1.0 / 3.0)
        split = np.ones(k)
        for child in shapes[i + 1 :]:
            if child.parent == i and child.branch_index < k - 1:
                split[child.branch_index + 1] *= (1.0 - child.flow_fraction) ** (1.0 / 3.0)
        factors = np.where(split < 1.0, split, taper)  # no taper across a split: Murray holds exactly
        factors[0] = 1.0
        radii.append(start * np.cumprod(factors))
    return radii
