"""Dynamic window approach: local collision-free velocity selection.

Every control period the velocities reachable within one period under the
robot's acceleration limits (the dynamic window) are sampled. Each sample
``(v, w)`` is a circular arc; an arc is admissible only if, along the distance
the robot covers in ``sim_time`` and at least the distance it needs to brake
to a stop, its disc (radius plus ``safety_margin``) touches no obstacle
point. The contact distances are exact (closed form per arc and point, see
:mod:`toponav.control._dwa_kernels`). Admissible arcs are scored by heading
to and progress toward the target, clearance, speed and closeness to a
preferred command (for example the path follower's); with no admissible arc
the robot stops and turns on the spot, which never moves its disc.

Points already inside the safety distance (the robot was pushed there, or the
scan is noisy) do not freeze the robot: for them an arc is rejected only if
it comes closer still, so the robot may back away along any arc that opens
the gap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from toponav.control import _dwa_kernels as K
from toponav.core.errors import ConfigError
from toponav.core.types import Command, RobotSpec

_STOP_TURN = 0.5  # [rad] a blocked robot turns at least this far off a target dead ahead
_PI = np.pi
_CRAWL = 0.05  # [m/s] below this the robot only creeps: squeezing is tried (see DWAConfig.squeeze_margin)


@dataclass(frozen=True)
class DWAConfig:
    """Parameters of :class:`DynamicWindow`.

    Parameters
    ----------
    dt
        Control period [s]: the window spans what the accelerations reach in it.
    sim_time
        Horizon [s] over which each arc must stay clear and is scored.
    sim_dt
        Time step [s] of the poses used for scoring (not for collision checks,
        which are exact).
    v_samples, w_samples
        Samples of the linear and angular velocity across the window.
    safety_margin
        Extra distance [m] beyond the robot radius to keep from every point.
    max_speed
        Speed limit [m/s]; None takes the robot's.
    min_speed
        Lowest linear speed [m/s] considered (0: no reversing).
    heading_weight, progress_weight, clearance_weight, free_weight, speed_weight, preferred_weight
        Weights of the score terms, each in [0, 1]: facing the target,
        getting closer to it, clearance along the horizon (up to
        ``clearance_cap``), free distance ahead (how far the arc, continued,
        runs before it meets an obstacle, up to ``free_cap``; for turning on
        the spot, the free distance straight ahead of the new heading), speed,
        and closeness to the preferred command. The free-distance term is the
        "dist" of the original dynamic window approach: it steers away from an
        obstacle well before the obstacle blocks the arcs, and turns a robot
        that stopped in front of one toward open space.
    clearance_cap
        Clearance [m] beyond which more does not score more.
    free_cap
        Free distance [m] beyond which more does not score more.
    pass_through_clearance
        A preferred command whose arc keeps at least this clearance [m] is
        returned as it is (clipped to the window), without scoring.
    clear_time
        Time [s] of travel an arc must be clear for to be admissible (and in
        any case one period plus the braking distance); None takes
        ``sim_time``. A shorter time lets the robot turn through a door or
        round a corner at speed, where no single arc of ``sim_time`` fits;
        arcs are still scored over ``sim_time``.
    squeeze_margin, squeeze_speed
        When no arc of at least 5 cm/s keeps ``safety_margin``, arcs no faster than
        ``squeeze_speed`` [m/s] that keep ``squeeze_margin`` [m] become
        admissible: the robot creeps through a door barely wider than itself
        instead of turning on the spot in front of it for ever. None (the
        default) never squeezes.
    """

    dt: float = 0.1
    sim_time: float = 1.5
    sim_dt: float = 0.1
    v_samples: int = 11
    w_samples: int = 21
    safety_margin: float = 0.05
    max_speed: float | None = None
    min_speed: float = 0.0
    heading_weight: float = 0.6
    progress_weight: float = 1.0
    clearance_weight: float = 0.4
    free_weight: float = 0.6
    speed_weight: float = 0.3
    preferred_weight: float = 1.5
    clearance_cap: float = 0.5
    free_cap: float = 2.0
    pass_through_clearance: float = 0.3
    clear_time: float | None = None
    squeeze_margin: float | None = None
    squeeze_speed: float = 0.15

    def __post_init__(self) -> None:
        for name in ("dt", "sim_time", "sim_dt", "clearance_cap", "free_cap"):
            v = getattr(self, name)
            if not (v > 0 and np.isfinite(v)):
                raise ConfigError(f"dwa.{name} must be positive, got {v!r}")
        for name in ("v_samples", "w_samples"):
            if int(getattr(self, name)) < 2:
                raise ConfigError(f"dwa.{name} must be >= 2, got {getattr(self, name)!r}")
        if not 0 <= self.safety_margin <= self.clearance_cap:
            raise ConfigError(f"dwa.safety_margin must be in [0, clearance_cap], got {self.safety_margin!r}")
        if self.max_speed is not None and not self.max_speed > 0:
            raise ConfigError(f"dwa.max_speed must be positive, got {self.max_speed!r}")
        if self.min_speed < 0:
            raise ConfigError(
                f"dwa.min_speed must be >= 0 (reversing is not supported), got {self.min_speed!r}"
            )
        for name in (
            "heading_weight",
            "progress_weight",
            "clearance_weight",
            "free_weight",
            "speed_weight",
            "preferred_weight",
        ):
            if not getattr(self, name) >= 0:
                raise ConfigError(f"dwa.{name} must be >= 0, got {getattr(self, name)!r}")
        if self.squeeze_margin is not None and not 0.0 <= self.squeeze_margin <= self.safety_margin:
            raise ConfigError(
                f"dwa.squeeze_margin must be in [0, safety_margin], got {self.squeeze_margin!r}"
            )
        if not self.squeeze_speed > 0:
            raise ConfigError(f"dwa.squeeze_speed must be positive, got {self.squeeze_speed!r}")
        if self.clear_time is not None and not (self.clear_time >= 0 and np.isfinite(self.clear_time)):
            raise ConfigError(f"dwa.clear_time must be >= 0, got {self.clear_time!r}")
        if not self.pass_through_clearance >= 0:
            raise ConfigError(f"dwa.pass_through_clearance must be >= 0, got {self.pass_through_clearance!r}")


@dataclass(frozen=True)
class DWAResult:
    """Diagnostics of the last :meth:`DynamicWindow.compute` call."""

    command: Command
    candidates: np.ndarray
    """``(N, 2)`` sampled ``(v, w)``."""
    admissible: np.ndarray
    """``(N,)`` bool: arc clear of every obstacle."""
    scores: np.ndarray
    """``(N,)`` total score (-inf where not admissible or not scored)."""
    mode: str
    """``"preferred"`` (passed through), ``"scored"``, ``"squeeze"`` (scored among the slow arcs
    that keep only ``squeeze_margin``) or ``"stop"`` (no admissible arc)."""


class DynamicWindow:
    """Dynamic-window local planner for a disc-shaped differential-drive robot.

    Parameters
    ----------
    config
        Sampling, safety and scoring parameters.
    robot
        Radius, velocity and acceleration limits.
    """

    def __init__(self, config: DWAConfig | None = None, robot: RobotSpec | None = None) -> None:
        self.config = config or DWAConfig()
        self.robot = robot or RobotSpec()
        vmax = self.robot.max_speed if self.config.max_speed is None else self.config.max_speed
        self.max_speed = float(min(vmax, self.robot.max_speed))
        if self.config.min_speed > self.max_speed:
            raise ConfigError(
                f"dwa.min_speed {self.config.min_speed} exceeds the speed limit {self.max_speed}"
            )
        self.last: DWAResult | None = None

    def window(self, v_now: float, w_now: float) -> tuple[float, float, float, float]:
        """``(v_lo, v_hi, w_lo, w_hi)``: velocities reachable within one period."""
        cfg, rb = self.config, self.robot
        dv = rb.max_accel * cfg.dt
        dw = rb.max_angular_accel * cfg.dt
        v_hi = min(self.max_speed, v_now + dv)
        v_lo = max(cfg.min_speed, v_now - dv)
        v_lo = min(v_lo, v_hi)
        v_hi = max(v_hi, v_lo)
        wmax = rb.max_angular_speed
        w_hi = min(wmax, w_now + dw)
        w_lo = max(-wmax, w_now - dw)
        w_lo, w_hi = min(w_lo, w_hi), max(w_lo, w_hi)
        return v_lo, v_hi, w_lo, w_hi

    def required_length(self, v: np.ndarray) -> np.ndarray:
        """Distance [m] an arc at speed ``v`` must be clear for: ``clear_time`` (default the
        horizon) of travel, and at least one period plus the braking distance."""
        cfg = self.config
        horizon = cfg.sim_time if cfg.clear_time is None else cfg.clear_time
        return np.maximum(v * horizon, v * cfg.dt + v * v / (2.0 * self.robot.max_accel))

    def compute(
        self,
        v_now: float,
        w_now: float,
        target_base,
        obstacles_base,
        preferred: Command | None = None,
    ) -> Command:
        """Choose the next velocity command.

        Parameters
        ----------
        v_now, w_now
            Current velocities [m/s], [rad/s] (the last command).
        target_base
            ``(2,)`` point [m] in ``base_link`` the robot should head for.
        obstacles_base
            ``(M, 2)`` obstacle points [m] in ``base_link`` (scan endpoints);
            non-finite rows are ignored.
        preferred
            The command the robot would take without obstacles, or None.

        Returns
        -------
        Command
            A command inside the dynamic window whose arc is clear, or, when
            none is, ``v = 0`` with a turn toward the target.
        """
        cfg, rb = self.config, self.robot
        v_now, w_now = float(v_now), float(w_now)
        target = np.asarray(target_base, dtype=np.float64).reshape(-1)[:2]
        obs = np.asarray(obstacles_base, dtype=np.float64).reshape(-1, 2)
        obs = obs[np.all(np.isfinite(obs), axis=1)]
        v_lo, v_hi, w_lo, w_hi = self.window(v_now, w_now)

        # Candidates: the preferred command first (clipped to the window), then a grid.
        vs = np.linspace(v_lo, v_hi, int(cfg.v_samples))
        ws = np.linspace(w_lo, w_hi, int(cfg.w_samples))
        if w_lo < 0.0 < w_hi:
            ws = np.append(ws, 0.0)
        vv, ww = np.meshgrid(vs, ws, indexing="ij")
        cand_v, cand_w = vv.ravel(), ww.ravel()
        if preferred is not None:
            pv = float(np.clip(preferred.v, v_lo, v_hi))
            pw = float(np.clip(preferred.w, w_lo, w_hi))
            cand_v = np.concatenate([[pv], cand_v])
            cand_w = np.concatenate([[pw], cand_w])

        r_body = rb.radius
        r_safe = r_body + cfg.safety_margin
        lengths = self.required_length(cand_v)
        d0 = np.hypot(obs[:, 0], obs[:, 1])
        reach = max(float(lengths.max()) + r_body + cfg.clearance_cap, cfg.free_cap + r_safe)
        near = np.flatnonzero(d0 <= reach)
        near = near[np.argsort(d0[near], kind="stable")]  # nearest first: the kernel's pruning bites sooner
        px, py, d0 = obs[near, 0].copy(), obs[near, 1].copy(), d0[near]
        r_contact = np.minimum(r_safe, d0 - 1e-6)
        s_free, clear = K.arc_checks(
            cand_v, cand_w, lengths, px, py, d0, r_contact, r_body, cfg.clearance_cap
        )
        admissible = s_free >= lengths
        squeezed = False
        if cfg.squeeze_margin is not None and not np.any(admissible & (cand_v >= _CRAWL)):
            r_sq = np.minimum(r_body + cfg.squeeze_margin, d0 - 1e-6)
            s_sq, clear_sq = K.arc_checks(cand_v, cand_w, lengths, px, py, d0, r_sq, r_body, cfg.clearance_cap)
            adm_sq = (s_sq >= lengths) & (cand_v <= cfg.squeeze_speed)
            if np.any(adm_sq & (cand_v >= _CRAWL)):
                s_free, clear, admissible, r_contact, squeezed = s_sq, clear_sq, adm_sq, r_sq, True
        scores = np.full(len(cand_v), -np.inf)
        cands = np.stack([cand_v, cand_w], axis=-1)

        if (
            preferred is not None
            and not squeezed
            and admissible[0]
            and clear[0] >= min(cfg.pass_through_clearance, cfg.clearance_cap)
        ):
            cmd = Command(float(cand_v[0]), float(cand_w[0]))
            self.last = DWAResult(cmd, cands, admissible, scores, "preferred")
            return cmd

        if not admissible.any():
            cmd = self._blocked_turn(target, px, py, r_contact, w_lo, w_hi)
            self.last = DWAResult(cmd, cands, admissible, scores, "stop")
            return cmd

        idx = np.flatnonzero(admissible)
        sv, sw = cand_v[idx], cand_w[idx]
        free = s_free[idx].copy()
        spin = sv <= 0.0
        if spin.any():
            free[spin] = self._free_ahead(sw[spin] * cfg.sim_time, px, py, r_contact)
        total = self._score(sv, sw, clear[idx], free, target, preferred)
        scores[idx] = total
        best = idx[int(np.argmax(total))]
        cmd = Command(float(cand_v[best]), float(cand_w[best]))
        if abs(cmd.v) <= 1e-9 and abs(cmd.w) < 0.05 and w_hi - w_lo > 0.1:
            # Only turns on the spot are admissible and the best is no turn at all: the robot would
            # stand in front of the obstacle for ever. Turn as when every arc is blocked.
            cmd = self._blocked_turn(target, px, py, r_contact, w_lo, w_hi)
            self.last = DWAResult(cmd, cands, admissible, scores, "stop")
            return cmd
        self.last = DWAResult(cmd, cands, admissible, scores, "squeeze" if squeezed else "scored")
        return cmd

    def _blocked_turn(self, target, px, py, r_contact, w_lo: float, w_hi: float) -> Command:
        """Turn on the spot toward the target; with the target straight ahead, toward the side
        with more room (turning toward it would be no turn at all, and the robot would wait for ever)."""
        rb = self.robot
        bearing = float(np.arctan2(target[1], target[0])) if np.any(target) else 0.0
        if abs(bearing) < _STOP_TURN:
            side = self._free_ahead(np.array([_STOP_TURN, -_STOP_TURN]), px, py, r_contact)
            bearing = _STOP_TURN if side[0] >= side[1] else -_STOP_TURN
        w = float(np.clip(np.clip(bearing, -rb.max_angular_speed, rb.max_angular_speed), w_lo, w_hi))
        return Command(0.0, w)

    @staticmethod
    def _free_ahead(theta, px, py, r_contact) -> np.ndarray:
        """Free distance [m] of a straight line from the origin along each heading ``theta`` ``(K,)``."""
        if len(px) == 0:
            return np.full(len(theta), np.inf)
        c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
        fwd = c * px[None, :] + s * py[None, :]
        lat = -s * px[None, :] + c * py[None, :]
        h2 = r_contact[None, :] ** 2 - lat**2
        hit = (h2 > 0) & (fwd + np.sqrt(np.maximum(h2, 0.0)) > 0)
        s_in = np.where(hit, np.maximum(fwd - np.sqrt(np.maximum(h2, 0.0)), 0.0), np.inf)
        return s_in.min(axis=1)

    def _score(self, v, w, clear, free, target, preferred: Command | None) -> np.ndarray:
        cfg = self.config
        n_t = max(1, int(round(cfg.sim_time / cfg.sim_dt)))
        t = np.arange(1, n_t + 1) * (cfg.sim_time / n_t)
        wt = w[:, None] * t[None, :]
        turning = np.abs(w) > 1e-9
        w_safe = np.where(turning, w, 1.0)
        x = np.where(turning[:, None], (v / w_safe)[:, None] * np.sin(wt), v[:, None] * t[None, :])
        y = np.where(turning[:, None], (v / w_safe)[:, None] * (1.0 - np.cos(wt)), 0.0)
        dx, dy = target[0] - x, target[1] - y
        d = np.hypot(dx, dy)
        d_start = float(np.hypot(target[0], target[1]))
        # The last sample at (about) the closest approach: for turning on the spot, the end.
        k = d.shape[1] - 1 - np.argmin(d[:, ::-1], axis=1)
        rows = np.arange(len(v))
        d_min = d[rows, k]
        bearing = np.arctan2(dy[rows, k], dx[rows, k]) - wt[rows, k]
        bearing = (bearing + _PI) % (2.0 * _PI) - _PI
        heading = np.where(d_min < 0.1, 1.0, 1.0 - np.abs(bearing) / _PI)
        progress = np.clip((d_start - d_min) / (self.max_speed * cfg.sim_time), -1.0, 1.0)
        clearance = np.clip(clear / cfg.clearance_cap, 0.0, 1.0)
        free_score = np.minimum(free, cfg.free_cap) / cfg.free_cap
        speed = v / self.max_speed
        total = (
            cfg.heading_weight * heading
            + cfg.progress_weight * progress
            + cfg.clearance_weight * clearance
            + cfg.free_weight * free_score
            + cfg.speed_weight * speed
        )
        if preferred is not None:
            dv = (v - preferred.v) / self.max_speed
            dw = (w - preferred.w) / self.robot.max_angular_speed
            total = total + cfg.preferred_weight * (1.0 - np.minimum(1.0, np.hypot(dv, dw)))
        return total
