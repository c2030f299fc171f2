"""A route-following controller that sees only the tracked tip and the planned route (image pixels).

Each control tick (one per frame) it gets the tracked tip and returns a command (advance mm, rotate deg):

- **Progress** is the tip's arc position on the planned route (nearest route point within a window around the
  last progress, so loops and side-by-side vessels do not make it jump).
- **Junctions** come with the route (the planner's junction decisions, or the true bifurcations for the
  ground-truth route). For each, the route's direction ``junction_reach_px`` before and after it gives the
  turn phi (positive = left on the monitor). The rotation that aims the bent tip there follows from the
  J-tip's projection model (``angionav.sim.wire``): the bend projects at ``atan(tan(bend) cos(theta))`` to the
  left of the shaft, so ``theta* = arccos(tan(phi) / tan(bend))`` (clipped; turns under ``straight_deg``
  aim straight on, theta* = 90).
- **Branches not taken**: where the route's source knows them (the roadmap's vessels for the true route, the
  graph's other edges at a planner's junction), the aim is instead the rotation whose projected bend best
  separates the route's branch from them (:func:`aim_between_deg`): at a side branch that leaves at a small
  angle, "straight on" (theta 90) sits on the boundary between the two, the full bend away from it does not.
- **Skeleton routes** (a planner's route, given with the vessel mask it was planned on): its junctions are
  skeleton nodes, which lie past the branch point where two tubes merge in 2D; with ``anchor_junctions`` each
  moves back to where the mask splits, with the branch directions of the mask's lumens beyond
  (:mod:`angionav.sim.anchor`), and its aim is held up to the skeleton node. Such a route also runs off the
  vessel's centreline by a few px where tubes merge, so its on-route band is ``skeleton_off_route_px``.
- **Aiming** (``approach_px`` before a junction): a PID on the rotation error ``theta* - theta_hat`` turns the
  wire (rate-limited) while it creeps forward at ``approach_speed_mm_s`` once aimed. ``theta_hat`` is the
  controller's estimate of the tip's rotation (the sum of its commands); backlash and twist make it wrong.
- **Wrong entry**: the tracked tip farther than ``off_route_px`` from the route for ``confirm_frames`` frames.
  The controller retracts what it pushed in since it reached the junction it last passed on the route, plus
  ``retract_margin_mm``, until the tip is back on the route, then retries that junction with the next of
  ``retry_aims`` (``side``: the full bend towards the route's side, ``straight``, ``opposite``, ``back``:
  the bend on the other side of the ray, and plain rotations); when they are used up it goes back to the
  junction before (a wrong entry there can run beside the route in 2D, unseen, past later junctions) and
  retries there, giving the later ones their aims again; it gives up when the first junction's are used up.
  Pushing in ``lost_mm`` without 1 px of progress along the route also counts as a wrong entry (a wrong
  branch that runs close to the route in 2D, or a distal end).
- **Stop**: tracked tip within ``arrive_px`` of the target (arrived), the tip moved less than ``stall_px`` over
  the last ``stall_frames`` advancing frames with no progress along the route (stalled: e.g. the wire reached
  a distal end that is not the target), or gave up (retries used up, or a retraction longer than
  ``max_retract_mm`` did not bring the tip back onto the route).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from angionav.sim.config import ControllerConfig, from_dict
from angionav.sim.polyline import densify


def signed_turn_deg(d_in: np.ndarray, d_out: np.ndarray) -> float:
    """Signed angle (deg) from ``d_in`` to ``d_out``, (row, col) vectors; positive = a left turn on the monitor."""
    left = np.array([-d_in[1], d_in[0]])
    return float(np.degrees(np.arctan2(d_out @ left, d_out @ d_in)))


def aim_rotation_deg(turn_deg: float, bend_deg: float, straight_deg: float) -> float:
    """theta* in [0, 180] that points the bent tip's projection along a turn of ``turn_deg`` (see module doc)."""
    if abs(turn_deg) < straight_deg:
        return 90.0
    c = np.tan(np.radians(np.clip(turn_deg, -89.0, 89.0))) / np.tan(np.radians(bend_deg))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def wrap_deg(a: float) -> float:
    return float((a + 180.0) % 360.0 - 180.0)


def projected_bend_deg(theta_deg: np.ndarray | float, bend_deg: float) -> np.ndarray:
    """Where the controller's model puts the bent tip in 2D: ``atan(tan(bend) cos(theta))`` left of the shaft."""
    return np.degrees(np.arctan(np.tan(np.radians(bend_deg)) * np.cos(np.radians(theta_deg))))


def aim_between_deg(turn_deg: float, others_deg: list[float], bend_deg: float) -> float:
    """theta* in [0, 180] that best separates the route's branch (``turn_deg``) from the branches not taken
    (``others_deg``), all relative to the incoming direction: the rotation whose projected bend (the
    controller's model, :func:`projected_bend_deg`) is closer to the route's branch than to any other by the
    widest margin, i.e. the tip is aimed away from the wrong branches rather than only at the right one."""
    theta = np.arange(0.0, 180.5, 1.0)
    tip = np.radians(projected_bend_deg(theta, bend_deg))
    own = np.cos(tip - np.radians(turn_deg))
    rival = np.max([np.cos(tip - np.radians(o)) for o in others_deg], axis=0)
    margin = own - rival
    best = np.flatnonzero(margin >= margin.max() - 1e-9)
    return float(theta[best[len(best) // 2]])  # the middle of a plateau (e.g. both full bends)


@dataclass
class Junction:
    """A junction on the route: arc position ``s_px``, pixel ``rc``, turn (deg, + left) and the aimed rotation."""

    s_px: float
    rc: np.ndarray
    turn_deg: float
    theta_deg: float
    retries: int = 0
    insert_at: float | None = None  # the controller's commanded insertion when it reached this junction
    others_deg: list[float] = field(default_factory=list)  # turns (deg, + left) of the branches not taken
    hold_px: float | None = None  # keep the aim until this arc position (a re-anchored junction: its skeleton node)


@dataclass
class Command:
    advance_mm: float
    rotate_deg: float
    state: str


@dataclass
class Controller:
    """See the module doc. Build with :meth:`create`."""

    route: np.ndarray
    arc: np.ndarray
    junctions: list[Junction]
    target_rc: np.ndarray
    cfg: ControllerConfig
    dt: float
    bend_deg: float
    theta_hat: float
    off_route_px: float = 5.0
    state: str = "acquire"
    progress: float = 0.0
    passed: int = 0
    off_count: int = 0
    retract_frames: int = 0
    retract_to: float = 0.0
    inserted: float = 0.0
    gain_at: float = 0.0
    gain_progress: float = 0.0
    peak: float = 0.0
    retry_junction: int | None = None
    recent: list = field(default_factory=list)
    integral: float = 0.0
    prev_error: float | None = None
    retractions: int = 0
    wrong_entries_detected: int = 0
    log: list[str] = field(default_factory=list)

    @classmethod
    def create(
        cls,
        route_rc: np.ndarray,
        junction_rcs: list,
        target_rc,
        cfg: ControllerConfig | dict | None,
        frame_rate_hz: float,
        bend_deg: float,
        initial_rotation_deg: float = 90.0,
        start_rc=None,
        junction_others: list | None = None,
        mask: np.ndarray | None = None,
    ) -> Controller:
        """``start_rc``: where the wire starts (the catheter's end). A planner's route starts at the source snapped to
        its skeleton, which can lie a few px down the vessel: until the tip first reaches the route the controller
        only advances (acquiring it), with the wrong-entry check off.

        ``junction_others``: for each of ``junction_rcs``, the branches the route does not take there, each a
        (K, 2) pixel polyline leaving the junction (the roadmap's vessels, or the planner graph's edges); with
        them the aim separates the route's branch from these (:func:`aim_between_deg`), without them it
        follows the route's turn alone (:func:`aim_rotation_deg`).

        ``mask``: the vessel mask the route was planned on (a skeleton route); with ``anchor_junctions`` each
        junction moves back to where the mask splits, its directions those of the lumens beyond
        (:func:`angionav.sim.anchor.anchor_junctions`)."""
        cfg = from_dict(ControllerConfig, cfg, "controller")
        route = densify(np.asarray(route_rc, dtype=np.float64))
        arc = np.arange(len(route)) * 0.5
        junctions = []
        others_all = list(junction_others) if junction_others is not None else [[] for _ in junction_rcs]
        outs: list = [None] * len(junction_rcs)
        holds: list = [None] * len(junction_rcs)
        if mask is not None and cfg.anchor_junctions and len(junction_rcs):
            from angionav.sim.anchor import anchor_junctions, controller_inputs

            junction_rcs, others_all, outs, holds = controller_inputs(
                anchor_junctions(route_rc, junction_rcs, others_all, mask)
            )
        reach = int(round(cfg.junction_reach_px / 0.5))
        for rc, others, out, hold in zip(junction_rcs, others_all, outs, holds):
            rc = np.asarray(rc, dtype=np.float64)
            i = int(np.argmin(np.linalg.norm(route - rc, axis=1)))
            a, b = route[max(i - reach, 0)], route[min(i + reach, len(route) - 1)]
            if out is not None:
                b = np.asarray(out, dtype=np.float64)
            d_in, d_out = route[i] - a, b - route[i]
            if np.linalg.norm(d_in) < 1e-6 or np.linalg.norm(d_out) < 1e-6:
                continue
            d_in = d_in / np.linalg.norm(d_in)
            turn = signed_turn_deg(d_in, d_out / np.linalg.norm(d_out))
            other_turns = []
            for poly in others:
                poly = densify(np.asarray(poly, dtype=np.float64))
                if len(poly) < 2:
                    continue
                d = poly[min(reach, len(poly) - 1)] - route[i]
                if np.linalg.norm(d) > 1e-6:
                    other_turns.append(signed_turn_deg(d_in, d / np.linalg.norm(d)))
            hold_px = None if hold is None else float(arc[int(np.argmin(np.linalg.norm(route - hold, axis=1)))])
            junctions.append(Junction(float(arc[i]), rc, turn, 0.0, others_deg=other_turns, hold_px=hold_px))
        junctions.sort(key=lambda j: j.s_px)
        unique: list[Junction] = []
        for j in junctions:  # siblings leaving one point (the left main's split) are one junction
            if not unique or j.s_px - unique[-1].s_px > 2.0:
                unique.append(j)
            else:
                unique[-1].others_deg += j.others_deg
        for j in unique:
            j.theta_deg = (
                aim_between_deg(j.turn_deg, j.others_deg, bend_deg)
                if j.others_deg
                else aim_rotation_deg(j.turn_deg, bend_deg, cfg.straight_deg)
            )
        return cls(
            route,
            arc,
            unique,
            np.asarray(target_rc, dtype=np.float64),
            cfg,
            1.0 / frame_rate_hz,
            float(bend_deg),
            float(initial_rotation_deg),
            float(cfg.skeleton_off_route_px if mask is not None else cfg.off_route_px),
        )

    # --- observation -------------------------------------------------------------------------------------
    def _locate(self, tip_rc: np.ndarray, back_px: float = 25.0, ahead_px: float = 10.0) -> tuple[float, float]:
        """(arc position on the route, distance to it) of the tip, searched near the current progress (the tip
        moves a few px per frame: a wider window would let it jump to another part of a looping route)."""
        lo = np.searchsorted(self.arc, self.progress - back_px)
        hi = np.searchsorted(self.arc, self.progress + ahead_px) + 1
        d = np.linalg.norm(self.route[lo:hi] - tip_rc, axis=1)
        k = int(np.argmin(d))
        return float(self.arc[lo + k]), float(d[k])

    def _next_junction(self) -> Junction | None:
        for j in self.junctions:
            end = j.s_px + self.cfg.pass_px * 0.5
            if j.hold_px is not None:  # a re-anchored junction: the tubes are merged up to its skeleton node
                end = max(end, j.hold_px)
            if self.progress < end:
                return j
        return None

    # --- rotation ------------------------------------------------------------------------------------------
    def _pid(self, theta_star: float) -> float:
        if not self.cfg.rotate:
            return 0.0
        e = wrap_deg(theta_star - self.theta_hat)
        self.integral += e * self.dt
        de = 0.0 if self.prev_error is None else (e - self.prev_error) / self.dt
        self.prev_error = e
        u = self.cfg.kp * e + self.cfg.ki * self.integral + self.cfg.kd * de
        limit = self.cfg.max_rotation_deg_s * self.dt
        step = float(np.clip(u * self.dt, -limit, limit))
        if abs(step) > abs(e):  # never overshoot within one tick
            step = e
        self.theta_hat += step
        return step

    def _reset_pid(self) -> None:
        self.integral, self.prev_error = 0.0, None

    # --- one tick ------------------------------------------------------------------------------------------
    def step(self, tip_rc: np.ndarray) -> Command:
        """The command for this frame given the tracked tip (row, col)."""
        cmd = self._step(tip_rc)
        self.inserted += cmd.advance_mm
        return cmd

    def _step(self, tip_rc: np.ndarray) -> Command:
        c = self.cfg
        tip_rc = np.asarray(tip_rc, dtype=np.float64)
        s, dist = self._locate(tip_rc, ahead_px=0.0 if self.state == "retract" else 10.0)
        if self.state in ("arrived", "stalled", "gave_up"):
            return Command(0.0, 0.0, self.state)
        if float(np.linalg.norm(tip_rc - self.target_rc)) <= c.arrive_px:
            self.state = "arrived"
            return Command(0.0, 0.0, self.state)

        if self.state == "retract":
            self.retract_frames += 1
            if self.retract_frames * self.dt * c.retract_speed_mm_s > c.max_retract_mm:  # e.g. at the ostium
                self.state = "gave_up"
                return Command(0.0, 0.0, self.state)
            if self.inserted <= self.retract_to and dist <= self.off_route_px:
                self.progress = self.peak = self.gain_progress = s
                self.gain_at = self.inserted
                self.state = "advance"
                self._reset_pid()
            else:
                return Command(-c.retract_speed_mm_s * self.dt, 0.0, "retract")

        on_route = dist <= self.off_route_px
        if self.state == "acquire":
            if not on_route:
                return self._stall_check(tip_rc, c.approach_speed_mm_s, 0.0, "acquire")
            self.state = "advance"
        if on_route:
            self.off_count = 0
            self.progress = max(self.progress, s)
            if self.progress >= self.gain_progress + 1.0:  # 1 px further along the route: progress
                self.gain_at, self.gain_progress = self.inserted, self.progress
            self.peak = max(self.peak, self.progress)
        else:
            self.off_count += 1
            if self.off_count >= c.confirm_frames:
                return self._wrong_entry()
        if self.inserted - self.gain_at > c.lost_mm:  # pushing in without progress along the route
            return self._wrong_entry()

        junction = self._next_junction()
        speed = c.advance_speed_mm_s
        theta_star = 90.0
        if junction is not None and junction.s_px - self.progress <= c.approach_px:
            if junction.insert_at is None:
                junction.insert_at = self.inserted
            theta_star = self._aim(junction)
            speed = c.approach_speed_mm_s
        if float(np.linalg.norm(tip_rc - self.target_rc)) <= c.approach_px:
            speed = c.approach_speed_mm_s
        rotate = self._pid(theta_star)
        aimed = abs(wrap_deg(theta_star - self.theta_hat)) <= c.align_tol_deg or not c.rotate
        if junction is not None and junction.s_px - self.progress <= c.approach_px and not aimed:
            return Command(0.0, rotate, "aim")
        return self._stall_check(tip_rc, speed, rotate, "advance")

    def _stall_check(self, tip_rc: np.ndarray, speed: float, rotate: float, state: str) -> Command:
        c = self.cfg
        entry = (tip_rc, self.progress)
        self.recent = [*self.recent[-(c.stall_frames - 1) :], entry] if c.stall_frames > 1 else [entry]
        (first, p0), (last, p1) = self.recent[0], self.recent[-1]
        # a route coiling in 2D brings the tip back near where it was: only no progress along it is a stall
        if len(self.recent) >= c.stall_frames and float(np.linalg.norm(last - first)) < c.stall_px and p1 - p0 < 1.0:
            self.state = "stalled"
            return Command(0.0, 0.0, self.state)
        return Command(speed * self.dt, rotate, state)

    def _aim(self, j: Junction) -> float:
        """theta* for junction ``j``: the model's rotation first, then the ``retry_aims`` in turn."""
        if j.retries == 0:
            return j.theta_deg
        aim = self.cfg.retry_aims[min(j.retries, len(self.cfg.retry_aims)) - 1]
        side = 0.0 if j.turn_deg >= 0 else 180.0
        if not isinstance(aim, str):
            return float(aim)
        back_side = 315.0 if side == 0.0 else 225.0
        return {
            "side": side,
            "straight": 90.0,
            "opposite": 180.0 - side,
            "back": 270.0,
            "back_side": back_side,
            "back_opposite": 540.0 - back_side,
        }[aim]

    def _wrong_entry(self) -> Command:
        """Retract to before the junction the tip left the route after; next retry there, or give up."""
        c = self.cfg
        self.off_count = 0
        self.wrong_entries_detected += 1
        before = [k for k, j in enumerate(self.junctions) if j.s_px <= self.peak + c.pass_px]
        if before:
            k = before[-1]
        else:  # left the route where no junction was listed: retry there as at a straight-on junction
            self.junctions.insert(0, Junction(0.0, self.route[0], 0.0, 90.0, insert_at=0.0))
            k = 0
        # a junction whose retries are used up was perhaps not the culprit: an earlier wrong entry can run
        # beside the route in 2D, undetected, past later junctions. Go back to the previous junction, retry
        # there, and give the later ones their full set of aims again; give up when the first is used up.
        while k >= 0 and self.junctions[k].retries >= len(c.retry_aims):
            k -= 1
        if k < 0:
            self.state = "gave_up"
            return Command(0.0, 0.0, self.state)
        for later in self.junctions[k + 1 :]:
            later.retries = 0
        j = self.junctions[k]
        j.retries += 1
        self.retractions += 1
        # pull back what was pushed in since the junction came within reach, plus a margin (commands, not the
        # image: a wrong branch can run close to the route in 2D), then check the tip is back on the route
        self.retract_to = (j.insert_at if j.insert_at is not None else self.inserted) - c.retract_margin_mm
        self.progress = min(self.progress, max(j.s_px - c.approach_px, 0.0))
        self.recent = []
        self.state = "retract"
        self.recent = []
        self.retract_frames = 0
        return Command(-c.retract_speed_mm_s * self.dt, 0.0, "retract")
