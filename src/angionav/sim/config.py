"""Settings of the closed-loop simulation (wire mechanics, frames, controller), checked once.

Hydra passes ``closed_loop.sim``, ``closed_loop.render`` and ``closed_loop.controller`` as plain keyword
arguments; :func:`from_dict` turns each into its dataclass and a bad value (a negative frame rate, an unknown
key) into a :class:`SimConfigError` with a one-line message (exit status 2 from ``evaluate.py``).
Angles are degrees, lengths millimetres unless a name says ``_px``, speeds per simulated second.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any, TypeVar

from angionav.errors import ConfigError

TRACKER_TRAIN_SEED_START = 200_000
"""Phantom seeds the tip tracker trains on (200000..): disjoint from segmentation/graph training (0..),
validation (50000..) and the Table III evaluation cases (100000..)."""
TRACKER_HELDOUT_SEED_START = 250_000
"""Held-out seeds for the tip tracker's error report (250000..), never trained on."""
CLOSED_LOOP_SEED_START = 300_000
"""Closed-loop benchmark cases (300000..): never seen by the tracker, the segmenter or the GAT."""
CLOSED_LOOP_TUNE_SEED_START = 350_000
"""Seeds the controller's mechanics were diagnosed and tuned on (350000.., ``closed_loop.seed_start=350000``):
disjoint from the benchmark's held-out cases (a 40-case table uses seeds below 302000)."""


RETRY_AIMS = ("side", "straight", "opposite", "back", "back_side", "back_opposite")
"""Aims the controller retries a junction with (``angionav.sim.controller.Controller._aim``)."""


class SimConfigError(ConfigError):
    """A closed-loop setting has an unusable value (one-line message)."""


@dataclass
class WireConfig:
    """Guidewire mechanics (see ``angionav.sim.wire``).

    Attributes:
        bend_deg: angle of the J-tip's fixed bend against the shaft.
        lookahead_mm: how far into each branch its projected direction is measured at a junction.
        tip_slip: each advance/retract moves ``d * (1 - u)``, u uniform in [0, tip_slip] (0 = no slip).
        rotation_backlash_deg: dead band between the rotation the robot applies and the tip's rotation.
        rotation_noise_deg: standard deviation of a random twist added to each rotation command.
        initial_rotation_deg: the tip's rotation at the start (90: bend along the ray, straight in 2D).
        start_mm: insertion depth at the start (from the ostium along the root vessel).
        radius_mm: wire radius (0.36 mm = 0.014 inch wire: 0.18 mm).
    """

    bend_deg: float = 45.0
    lookahead_mm: float = 2.0
    tip_slip: float = 0.1
    rotation_backlash_deg: float = 10.0
    rotation_noise_deg: float = 2.0
    initial_rotation_deg: float = 90.0
    start_mm: float = 2.0
    radius_mm: float = 0.18

    def __post_init__(self) -> None:
        _check(0.0 < self.bend_deg < 90.0, f"sim.bend_deg must lie in (0, 90) degrees, got {self.bend_deg}")
        _check(self.lookahead_mm > 0, f"sim.lookahead_mm must be > 0, got {self.lookahead_mm}")
        _check(0.0 <= self.tip_slip < 1.0, f"sim.tip_slip must lie in [0, 1), got {self.tip_slip}")
        _check(
            self.rotation_backlash_deg >= 0, f"sim.rotation_backlash_deg must be >= 0, got {self.rotation_backlash_deg}"
        )
        _check(self.rotation_noise_deg >= 0, f"sim.rotation_noise_deg must be >= 0, got {self.rotation_noise_deg}")
        _check(self.start_mm >= 0, f"sim.start_mm must be >= 0, got {self.start_mm}")
        _check(self.radius_mm > 0, f"sim.radius_mm must be > 0, got {self.radius_mm}")


@dataclass
class RenderConfig:
    """Fluoroscopy frames (see ``angionav.sim.frames``).

    Attributes:
        frame_rate_hz: frames (and control ticks) per simulated second.
        size: frame side in pixels (the phantom's ``size``).
        difficulty: the phantom's image difficulty (contrast, noise, blur, clutter).
        wire_attenuation: -log transmission at the wire's centre line before detector blur.
        tip_attenuation: the same for the radio-opaque distal coil (``tip_marker_mm`` long).
        tip_marker_mm: length of that coil.
        min_radius_px: the wire is rasterised at least this thick (a 0.18 mm wire is ~0.4 px at 256 px).
    """

    frame_rate_hz: float = 15.0
    size: int = 256
    difficulty: float = 0.5
    wire_attenuation: float = 0.35
    tip_attenuation: float = 0.9
    tip_marker_mm: float = 3.0
    min_radius_px: float = 0.8

    def __post_init__(self) -> None:
        _check(self.frame_rate_hz > 0, f"render.frame_rate_hz must be > 0, got {self.frame_rate_hz}")
        _check(self.size >= 32, f"render.size must be at least 32 pixels, got {self.size}")
        _check(0.0 <= self.difficulty <= 1.0, f"render.difficulty must lie in [0, 1], got {self.difficulty}")
        _check(self.wire_attenuation >= 0 and self.tip_attenuation >= 0, "render attenuations must be >= 0")
        _check(self.tip_marker_mm >= 0, f"render.tip_marker_mm must be >= 0, got {self.tip_marker_mm}")
        _check(self.min_radius_px > 0, f"render.min_radius_px must be > 0, got {self.min_radius_px}")


@dataclass
class ControllerConfig:
    """The route-following controller (see ``angionav.sim.controller``). Pixel values are at ``render.size``.

    Attributes:
        advance_speed_mm_s: advance speed away from junctions; approach_speed_mm_s near a junction or the target.
        retract_speed_mm_s: retraction speed after a wrong entry.
        max_rotation_deg_s: rotation speed limit.
        kp, ki, kd: PID gains on the rotation error (deg -> deg/s).
        align_tol_deg: the tip counts as aimed when the rotation error is below this.
        approach_px: start aiming this far (route arc length) before a junction.
        pass_px: a junction is passed once the tip is this far beyond it on the route.
        junction_reach_px: route length before / after a junction that defines its in / out directions.
        straight_deg: turns smaller than this are "straight on" (bend aimed along the ray).
        off_route_px: the tracked tip this far from the planned route ...
        confirm_frames: ... for this many frames in a row is a wrong entry.
        retract_margin_mm: retract this much more than was pushed in since the junction came within reach.
        retry_aims: what to aim at after the 1st, 2nd, ... wrong entry at one junction ("side": the full bend
            towards the route's turn (theta 0 or 180), "straight" (90: bend along the ray), "opposite"; "back",
            "back_side", "back_opposite": 270, and 270 -+ 45 towards the side / the opposite side, the bend
            turned to the other side of the ray, which is a different tip direction where the shaft is
            foreshortened); a number is a rotation in degrees. When a junction's aims are used up the
            controller goes back to the junction before it (an earlier wrong entry may have run beside the
            route unseen) and retries there; it gives up when the first junction's are used up.
        lost_mm: pushing this far in without progress along the route counts as a wrong entry.
        arrive_px: the tracked tip this close to the target stops the run (arrived).
        stall_frames, stall_px: the tracked tip moving less than ``stall_px`` over ``stall_frames`` advancing
            frames stops the run (stalled).
        max_retract_mm: a retraction longer than this gives up (the tip never came back onto the route).
        max_time_s: simulated time limit.
        rotate: False gives the trivial baseline that never rotates.
        anchor_junctions: when the controller is given the vessel mask (a planner's skeleton route), move each
            junction back to where the mask splits and take its branch directions from the lumens beyond
            (``angionav.sim.anchor``); no effect on routes given without a mask (the true route).
        skeleton_off_route_px: ``off_route_px`` for a route given with its mask: a skeleton route runs off the
            vessel's centreline by a few px where two tubes merge in 2D, the true route does not.
    """

    advance_speed_mm_s: float = 15.0
    approach_speed_mm_s: float = 6.0
    retract_speed_mm_s: float = 20.0
    max_rotation_deg_s: float = 360.0
    kp: float = 8.0
    ki: float = 0.0
    kd: float = 0.05
    align_tol_deg: float = 5.0
    approach_px: float = 10.0
    pass_px: float = 6.0
    junction_reach_px: float = 5.0
    straight_deg: float = 12.0
    off_route_px: float = 5.0
    confirm_frames: int = 3
    retract_margin_mm: float = 3.0
    retry_aims: list = field(
        default_factory=lambda: ["side", "straight", "opposite", "back", 135.0, 45.0, 225.0, 315.0]
    )
    lost_mm: float = 10.0
    arrive_px: float = 2.0
    stall_frames: int = 45
    stall_px: float = 1.0
    max_retract_mm: float = 80.0
    max_time_s: float = 60.0
    rotate: bool = True
    anchor_junctions: bool = True
    skeleton_off_route_px: float = 7.0

    def __post_init__(self) -> None:
        for name in (
            "advance_speed_mm_s",
            "approach_speed_mm_s",
            "retract_speed_mm_s",
            "max_rotation_deg_s",
            "align_tol_deg",
            "off_route_px",
            "skeleton_off_route_px",
            "arrive_px",
            "max_time_s",
            "junction_reach_px",
            "stall_px",
            "lost_mm",
            "max_retract_mm",
        ):
            _check(getattr(self, name) > 0, f"controller.{name} must be > 0, got {getattr(self, name)}")
        for name in ("kp", "ki", "kd", "approach_px", "pass_px", "straight_deg", "retract_margin_mm"):
            _check(getattr(self, name) >= 0, f"controller.{name} must be >= 0, got {getattr(self, name)}")
        _check(int(self.confirm_frames) >= 1, f"controller.confirm_frames must be >= 1, got {self.confirm_frames}")
        _check(int(self.stall_frames) >= 1, f"controller.stall_frames must be >= 1, got {self.stall_frames}")
        self.retry_aims = [v if isinstance(v, str) else float(v) for v in self.retry_aims]
        bad = [a for a in self.retry_aims if isinstance(a, str) and a not in RETRY_AIMS]
        _check(len(self.retry_aims) >= 1, "controller.retry_aims must name at least one aim")
        _check(not bad, f"controller.retry_aims: unknown {bad}; use {', '.join(RETRY_AIMS)}")


def _check(ok: bool, message: str) -> None:
    if not ok:
        raise SimConfigError(message)


T = TypeVar("T")


def from_dict(cls: type[T], values: Mapping[str, Any] | T | None, group: str) -> T:
    """``cls(**values)`` with unknown keys and wrong types reported as one-line :class:`SimConfigError`."""
    if isinstance(values, cls):
        return values
    values = dict(values or {})
    known = {f.name for f in fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(values) - known)
    if unknown:
        raise SimConfigError(f"unknown {group} settings {unknown}; valid ones are {sorted(known)}")
    try:
        return cls(**values)
    except TypeError as err:
        raise SimConfigError(f"{group}: {err}") from None
