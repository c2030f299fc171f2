"""One closed-loop run: render a frame, track the tip, let the controller command the wire, repeat.

The loop is what a robot would run (frame -> tracker -> controller -> actuators); the judge is the phantom's 3D
truth: success means the tip ended within ``success_mm`` (3D) of the target vessel's distal end with every
vessel the wire lies in on the true route. Wrong entries are counted from the truth too (each time the tip
entered a vessel off the true route), retractions from the controller.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from angionav.sim.controller import Controller
from angionav.sim.frames import FrameRenderer
from angionav.sim.wire import Guidewire

SUCCESS_MM = 2.0


@dataclass
class Episode:
    """Outcome of one run.

    Attributes:
        status: the controller's final state ("arrived", "stalled", "gave_up") or "timeout".
        success: judged from the 3D truth (see module doc); tip_error_mm: 3D tip-to-target distance at the end.
        time_s: simulated time to the stop; frames: frames rendered.
        wrong_entries: entries into vessels off the true route (truth); retractions: the controller's.
        track_errors_px: per-frame tracking error against the exact projected tip.
        frames_kept: rendered frames (when kept) as uint8 RGB with the tracked tip marked, for GIFs.
    """

    status: str
    success: bool
    tip_error_mm: float
    time_s: float
    frames: int
    wrong_entries: int
    retractions: int
    track_errors_px: np.ndarray
    final_chain: list[int]
    frames_kept: list[np.ndarray] = field(default_factory=list)

    @property
    def track_median_px(self) -> float:
        return float(np.median(self.track_errors_px)) if len(self.track_errors_px) else float("nan")


def _annotate(frame: np.ndarray, tracked: np.ndarray, route: np.ndarray, target: np.ndarray) -> np.ndarray:
    """uint8 RGB frame with the planned route (faint blue), target (green) and tracked tip (red cross)."""
    g = np.clip(np.round(frame * 255), 0, 255).astype(np.uint8)
    rgb = np.stack([g, g, g], axis=-1)
    h, w = g.shape
    for r, c in np.round(route[::2]).astype(int):
        if 0 <= r < h and 0 <= c < w:
            rgb[r, c] = (rgb[r, c] * 0.5 + np.array([40, 90, 255]) * 0.5).astype(np.uint8)
    for (r, c), colour, arm in (
        (np.round(target).astype(int), (40, 220, 40), 2),
        (np.round(tracked).astype(int), (255, 40, 40), 3),
    ):
        for d in range(-arm, arm + 1):
            for rr, cc in ((r + d, c), (r, c + d)):
                if 0 <= rr < h and 0 <= cc < w:
                    rgb[rr, cc] = colour
    return rgb


def run_episode(
    wire: Guidewire,
    controller: Controller,
    renderer: FrameRenderer | None,
    tracker,
    true_vessels: set[int],
    target_3d: np.ndarray,
    frame_rate_hz: float,
    max_time_s: float,
    keep_frames: bool = False,
    success_mm: float = SUCCESS_MM,
) -> Episode:
    """Run until the controller stops or ``max_time_s``; ``renderer=None`` skips rendering (truth tracker)."""
    dt = 1.0 / frame_rate_hz
    errors, kept = [], []
    n_frames, status = 0, "timeout"
    prior = controller.route[0]
    while n_frames * dt < max_time_s:
        wire.t = n_frames * dt
        frame = renderer.render(wire.polyline_3d()) if renderer is not None else None
        n_frames += 1
        track = tracker.track(frame, prior if n_frames == 1 else None)
        errors.append(float(np.linalg.norm(track.rc - wire.tip_rc())))
        cmd = controller.step(track.rc)
        if keep_frames and frame is not None:
            kept.append(_annotate(frame, track.rc, controller.route, controller.target_rc))
        if cmd.state in ("arrived", "stalled", "gave_up"):
            status = cmd.state
            break
        wire.rotate(cmd.rotate_deg)
        wire.advance(cmd.advance_mm)
    wrong = sum(1 for e in wire.events if e.kind == "enter" and e.vessel not in true_vessels)
    tip_err = float(np.linalg.norm(wire.tip_3d() - np.asarray(target_3d)))
    success = tip_err <= success_mm and set(wire.chain) <= set(true_vessels)
    return Episode(
        status,
        bool(success),
        tip_err,
        n_frames * dt,
        n_frames,
        wrong,
        controller.retractions,
        np.asarray(errors),
        list(wire.chain),
        kept,
    )
