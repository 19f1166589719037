"""Run the project's Monte Carlo localizer over a recorded robot log.

Two kinds of logs:

- **Corrected logs** (a reference pose per scan, e.g. the Radish
  ``*-corrected`` logs). Such logs hold no raw odometry, so odometry is made
  from consecutive reference poses with one of two noise models:

  - ``increment`` (:func:`increment_noise_odometry`, the default): each
    increment, seen from the previous pose, is split into its distance
    ``d`` (along its direction of travel) and its rotation ``dtheta``; the
    odometry reports ``d (1 + s_t n_1)`` along the same direction and
    ``dtheta (1 + s_r n_2)``, ``n_1, n_2 ~ N(0, 1)`` drawn afresh for every
    increment. ``--odom-noise 0.1,0.1`` is this "10 % per-increment noise":
    it scales only each increment's length and rotation, so driving
    straight never turns the heading, there is no sideways error, and,
    being drawn per increment, it averages out the more scans the log
    holds per metre.
  - ``drift`` (:func:`drift_odometry`, :class:`OdometryDrift`): errors that
    grow with the distance driven, whatever the scan rate: random walks
    along the travel, sideways and in heading with standard deviations per
    square root of a metre (and in rotation per square root of a radian),
    plus a systematic heading drift per metre (a wheel a little smaller
    than the other).

  Both draw from a generator seeded by the run's seed and integrate the
  noisy increments from the first reference pose. Every scan's estimate is
  compared with its reference pose.
- **Raw logs** (odometry only: ``mit-csail.clf``, the CMU Wean logs). The
  log's odometry drives the filter unchanged; what is reported is the
  **scan-to-map fit** at the estimate (:class:`ScanFit`: the share of beam
  end points within 2 cells of an occupied cell) and, with global
  initialisation, the log time until the filter has converged: the first
  scan from which the running median (over ``fit_window`` scans) of the fit
  stays at or above ``fit_threshold`` to the end of the log, and after which
  the estimate moves with the odometry (:func:`estimate_jumps`: a filter
  that jumps to another place later had not found the robot, however well
  its earlier, wrong pose fitted a look-alike part of the map). A raw log can
  also be scored against a corrected log of the same run
  (:meth:`toponav.io.logs.RobotLog.with_reference_from`): the reference then
  has gaps, the log's own odometry drives the filter and the scans with a
  reference pose are scored.

The filter is :class:`~toponav.localization.mcl.MonteCarloLocalizer`;
:func:`default_mcl_config` derives its odometry noise from the noise that
was added, with margins for the reference poses' own errors. For tracking,
its AMCL beam model is replaced by
:class:`~toponav.localization.sensor_models.ProductFieldModel` (the
filter's ``sensor_model = "likelihood_field_product"``): AMCL's ``1 + sum pz**3`` leaves
along-corridor errors of 10 % odometry noise uncorrected (see
``docs/real-data.md``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from toponav.core.errors import ConfigError
from toponav.core.se2 import compose, relative, transform_points, wrap_angle
from toponav.core.types import LaserScan
from toponav.localization.confidence import scan_fit
from toponav.localization.mcl import MCLConfig, MonteCarloLocalizer
from toponav.maps.distance import LikelihoodField
from toponav.maps.grid import OccupancyGrid

BEAM_MODELS = ("product", "amcl")
BEAM_MODEL_CHOICES = ("auto", *BEAM_MODELS)
# Product-model temperatures: tracking a corrected log, and everything else.
TRACKING_TEMPERATURE = 10.0
GLOBAL_TEMPERATURE = 30.0
# Motion-model alphas for a raw log's own odometry (noise unknown).
RAW_ODOMETRY_ALPHAS = (0.1, 0.01, 0.1, 0.01)

# Odometry increments shorter than this [m] have no direction of travel.
_SMALL_STEP = 1e-9


ODOMETRY_MODELS = ("increment", "drift")


def increment_noise_odometry(poses, trans_noise: float, rot_noise: float, rng: np.random.Generator) -> np.ndarray:
    """Odometry ``(S, 3)`` made from consecutive poses, each increment's length and rotation scaled by
    a relative error drawn for that increment (the ``increment`` model of the module docstring).

    Parameters
    ----------
    poses
        ``(S, 3)`` reference poses ``T_map_base``.
    trans_noise, rot_noise
        Relative standard deviations of each increment's distance and rotation.
    rng
        Draws ``(S - 1, 2)`` standard normals.

    Returns
    -------
    numpy.ndarray
        ``(S, 3)`` odometry ``T_odom_base``, starting at ``poses[0]``.
    """
    P = np.asarray(poses, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != 3:
        raise ConfigError(f"poses must be (S, 3), got shape {P.shape}")
    if not (trans_noise >= 0.0 and rot_noise >= 0.0):
        raise ConfigError(f"odometry noise must be >= 0, got {trans_noise!r}, {rot_noise!r}")
    out = np.empty_like(P)
    if P.shape[0] == 0:
        return out
    d = relative(P[:-1], P[1:])
    n = rng.standard_normal((max(P.shape[0] - 1, 0), 2))
    dist = np.hypot(d[:, 0], d[:, 1])
    scale = np.where(dist > _SMALL_STEP, (1.0 + trans_noise * n[:, 0]), 1.0)
    noisy = np.column_stack([d[:, 0] * scale, d[:, 1] * scale, d[:, 2] * (1.0 + rot_noise * n[:, 1])])
    out[0] = P[0]
    for i in range(noisy.shape[0]):
        out[i + 1] = compose(out[i], noisy[i])
    return out


@dataclass(frozen=True)
class OdometryDrift:
    """The ``drift`` odometry model (:func:`drift_odometry`): errors per distance driven.

    Parameters
    ----------
    along
        Standard deviation [m per sqrt(m)] of the error along the direction of travel.
    lateral
        Standard deviation [m per sqrt(m)] of the sideways error.
    heading
        Standard deviation [rad per sqrt(m)] of the heading's random walk while driving.
    rotation
        Standard deviation [rad per sqrt(rad)] of the error of a turn.
    heading_bias
        Systematic heading drift [rad/m] (positive: turns left), the same over the whole run.

    The defaults: 10 cm along and 3 cm sideways per sqrt(m), 0.03 rad (1.7 degrees) of heading
    per sqrt(m), 0.1 rad per sqrt(rad) of turning and 0.01 rad (0.6 degrees) of drift per metre.
    """

    along: float = 0.1
    lateral: float = 0.03
    heading: float = 0.03
    rotation: float = 0.1
    heading_bias: float = 0.01

    def __post_init__(self) -> None:
        for name in ("along", "lateral", "heading", "rotation"):
            v = getattr(self, name)
            if not (v >= 0.0 and math.isfinite(v)):
                raise ConfigError(f"odometry drift {name} must be a number >= 0, got {v!r}")
        if not math.isfinite(self.heading_bias):
            raise ConfigError(f"odometry drift heading_bias must be a finite number, got {self.heading_bias!r}")

    def as_list(self) -> list[float]:
        return [self.along, self.lateral, self.heading, self.rotation, self.heading_bias]


def drift_odometry(poses, drift: OdometryDrift, rng: np.random.Generator) -> np.ndarray:
    """Odometry ``(S, 3)`` from consecutive poses with errors that grow with the distance driven.

    Each increment, seen from the previous pose, has length ``d`` and rotation ``dtheta``; the
    odometry reports it moved by ``d + along sqrt(d) n_1`` along the direction of travel and
    ``lateral sqrt(d) n_2`` across it, and turned by ``dtheta + heading_bias d + heading sqrt(d) n_3
    + rotation sqrt(|dtheta|) n_4``, ``n_i ~ N(0, 1)`` drawn for every increment. The variances add
    up along the path, so the error after ``L`` metres is the same however finely the path is
    sliced into increments (scans).

    Parameters
    ----------
    poses
        ``(S, 3)`` reference poses ``T_map_base``.
    drift
        The model's parameters.
    rng
        Draws ``(S - 1, 4)`` standard normals.

    Returns
    -------
    numpy.ndarray
        ``(S, 3)`` odometry ``T_odom_base``, starting at ``poses[0]``.
    """
    if not isinstance(drift, OdometryDrift):
        raise ConfigError("drift must be an OdometryDrift")
    P = np.asarray(poses, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != 3:
        raise ConfigError(f"poses must be (S, 3), got shape {P.shape}")
    out = np.empty_like(P)
    if P.shape[0] == 0:
        return out
    d = relative(P[:-1], P[1:])
    n = rng.standard_normal((max(P.shape[0] - 1, 0), 4))
    dist = np.hypot(d[:, 0], d[:, 1])
    root = np.sqrt(dist)
    # Unit vectors along and across the direction of travel (x of the base for a step in place).
    moving = dist > _SMALL_STEP
    ux = np.where(moving, d[:, 0] / np.where(moving, dist, 1.0), 1.0)
    uy = np.where(moving, d[:, 1] / np.where(moving, dist, 1.0), 0.0)
    e_along = drift.along * root * n[:, 0]
    e_side = drift.lateral * root * n[:, 1]
    noisy = np.column_stack(
        [
            d[:, 0] + e_along * ux - e_side * uy,
            d[:, 1] + e_along * uy + e_side * ux,
            d[:, 2] + drift.heading_bias * dist + drift.heading * root * n[:, 2]
            + drift.rotation * np.sqrt(np.abs(d[:, 2])) * n[:, 3],
        ]
    )  # fmt: skip
    out[0] = P[0]
    for i in range(noisy.shape[0]):
        out[i + 1] = compose(out[i], noisy[i])
    return out


class ScanFit:
    """Share of a scan's beam end points within ``radius_cells`` cells of an occupied cell.

    Parameters
    ----------
    grid
        The map.
    radius_cells
        Tolerance in cells (distance between cell centres).
    field
        A precomputed :class:`~toponav.maps.distance.LikelihoodField` of ``grid``
        whose ``max_dist`` is at least the tolerance (e.g. the filter's).
    """

    def __init__(self, grid: OccupancyGrid, radius_cells: float = 2.0, field: LikelihoodField | None = None):
        if not (radius_cells >= 0.0 and np.isfinite(radius_cells)):
            raise ConfigError(f"radius_cells must be >= 0, got {radius_cells!r}")
        self.radius = float(radius_cells) * grid.resolution
        if field is None or field.max_dist <= self.radius or field.geometry != grid.geometry:
            field = LikelihoodField(grid, max(2.0 * self.radius, grid.resolution))
        self.field = field
        # Half a millimetre of slack: distances between cell centres are exact multiples.
        self._tol = self.radius + 5e-4 * grid.resolution

    def endpoints_map(self, pose, scan: LaserScan) -> np.ndarray:
        """End points ``(M, 2)`` [m] in the map frame of the scan's valid beams, seen from ``pose``."""
        T = compose(np.asarray(pose, dtype=np.float64), np.asarray(scan.T_base_laser, dtype=np.float64))
        return transform_points(T, scan.points_laser(only_valid=True)).reshape(-1, 2)

    def __call__(self, pose, scan: LaserScan) -> float:
        """The fit in ``[0, 1]``; NaN when the scan has no valid beam."""
        return scan_fit(self.field, pose, scan.points_base(only_valid=True), self._tol)

    def best_nearby(self, pose, scan: LaserScan, radius: float = 0.3, angle: float = 0.06, steps: int = 7) -> float:
        """Largest fit over a lattice of ``steps**3`` poses within ``radius`` [m], ``angle`` [rad].

        This is the fit the map allows near the estimate: when it stays below
        a threshold, no estimator could reach it there (the scan sees what the
        map does not hold).
        """
        p_laser = scan.points_laser(only_valid=True)
        if p_laser.shape[0] == 0:
            return float("nan")
        lin = np.linspace(-radius, radius, steps)
        ang = np.linspace(-angle, angle, steps)
        dx, dy, dth = np.meshgrid(lin, lin, ang, indexing="ij")
        poses = np.asarray(pose, dtype=np.float64) + np.column_stack([dx.ravel(), dy.ravel(), dth.ravel()])
        T = compose(poses, np.asarray(scan.T_base_laser, dtype=np.float64))
        pts = transform_points(T, p_laser)  # (K, M, 2)
        d = self.field.distance_at(pts)
        return float((d <= self._tol).mean(axis=1).max())


@dataclass(frozen=True)
class LogLocalizeConfig:
    """Parameters of :func:`localize_log`.

    Parameters
    ----------
    particles
        Number of particles.
    odom_noise
        ``(trans, rot)`` relative noise of the ``increment`` odometry model on corrected logs.
    odom_model
        How a corrected log's odometry is made from its reference: ``"increment"``
        (:func:`increment_noise_odometry` with ``odom_noise``) or ``"drift"``
        (:func:`drift_odometry` with ``odom_drift``).
    odom_drift
        The ``drift`` model's parameters.
    global_init
        Initialise uniformly over the free cells instead of at the first pose.
    global_match
        With ``global_init``: run the filter under the lost -> found policy of
        :class:`~toponav.localization.relocalize.Relocalizer` with its global scan matcher
        (the particle count stays ``particles``); otherwise the filter alone.
    init_pose
        Initial pose ``(x, y, theta)`` for a raw log without global initialisation.
    init_std
        Standard deviation ``(x, y, theta)`` [m, m, rad] of the initial cloud.
    diverge_m
        A tracking run diverged when an error exceeds this [m].
    fit_radius_cells, fit_threshold, fit_window
        Scan-to-map fit tolerance [cells], convergence threshold, and the
        running-median window [scans] used to decide convergence.
    jump_m, jump_rad
        A step whose estimate increment differs from the odometry increment
        by more than this [m] or [rad] is a jump (:func:`estimate_jumps`);
        convergence counts from after the last one.
    attainable_search
        For every scan whose fit falls below the threshold, also find the best
        fit within 0.3 m / 0.06 rad of the estimate (:meth:`ScanFit.best_nearby`),
        and report a second convergence time that asks, on such scans, only
        for ``min(attainable, threshold) - attainable_tol`` (the lattice
        maximum of a binary score is biased upwards, hence the tolerance).
    mcl
        Filter parameters; None derives them with :func:`default_mcl_config`.
    beam_model
        ``"product"`` (:class:`~toponav.localization.sensor_models.ProductFieldModel`), ``"amcl"`` (the filter's
        own AMCL likelihood field, ``1 + sum pz**3``, with augmented-MCL
        recovery for global initialisation) or ``"auto"``: ``product`` when
        tracking, ``amcl`` for global initialisation. On the Wean logs the
        sharp product model commits to one of the look-alike places along
        the corridor (doors every few metres) within the first scans and, with
        recovery off, cannot leave it; AMCL's flatter model plus recovery ends
        at the same place from every seed (see ``docs/real-data.md``).
    temperature
        Of the product model; None: :data:`TRACKING_TEMPERATURE` when tracking
        from a reference pose, :data:`GLOBAL_TEMPERATURE` otherwise (raw
        odometry and global search meet unmodelled people and doors, and a
        sharper posterior then locks onto a slightly wrong pose).
    floor
        Of the product model (:class:`~toponav.localization.sensor_models.ProductFieldConfig`); None: on exactly
        when the filter runs recovery (which needs absolute scores).
    max_scans
        Use only the first scans (an excerpt).
    """

    particles: int = 2000
    odom_noise: tuple[float, float] = (0.1, 0.1)
    odom_model: str = "increment"
    odom_drift: OdometryDrift = OdometryDrift()
    global_init: bool = False
    global_match: bool = True
    init_pose: tuple[float, float, float] | None = None
    init_std: tuple[float, float, float] = (0.05, 0.05, 0.02)
    diverge_m: float = 1.0
    fit_radius_cells: float = 2.0
    fit_threshold: float = 0.8
    fit_window: int = 5
    jump_m: float = 0.5
    jump_rad: float = 0.3
    attainable_search: bool = True
    attainable_tol: float = 0.05
    mcl: MCLConfig | None = None
    beam_model: str = "auto"
    temperature: float | None = None
    floor: bool | None = None
    max_scans: int | None = None

    def __post_init__(self) -> None:
        if int(self.particles) != self.particles or self.particles < 1:
            raise ConfigError(f"particles must be an integer >= 1, got {self.particles!r}")
        if len(self.odom_noise) != 2 or any(not (v >= 0.0 and math.isfinite(v)) for v in self.odom_noise):
            raise ConfigError(f"odom_noise must be two numbers >= 0 (trans, rot), got {self.odom_noise!r}")
        if self.odom_model not in ODOMETRY_MODELS:
            raise ConfigError(f"odom_model must be one of {', '.join(ODOMETRY_MODELS)}, got {self.odom_model!r}")
        if not isinstance(self.odom_drift, OdometryDrift):
            raise ConfigError("odom_drift must be an OdometryDrift")
        if len(self.init_std) != 3 or any(not (v >= 0.0 and math.isfinite(v)) for v in self.init_std):
            raise ConfigError(f"init_std must be three numbers >= 0, got {self.init_std!r}")
        if self.init_pose is not None and (
            len(self.init_pose) != 3 or not all(math.isfinite(v) for v in self.init_pose)
        ):
            raise ConfigError(f"init_pose must be three finite numbers (x, y, theta), got {self.init_pose!r}")
        if not (self.diverge_m > 0.0):
            raise ConfigError(f"diverge_m must be positive, got {self.diverge_m!r}")
        if not 0.0 <= self.fit_threshold <= 1.0:
            raise ConfigError(f"fit_threshold must be in [0, 1], got {self.fit_threshold!r}")
        if int(self.fit_window) != self.fit_window or self.fit_window < 1:
            raise ConfigError(f"fit_window must be an integer >= 1, got {self.fit_window!r}")
        if not (self.jump_m > 0.0 and self.jump_rad > 0.0):
            raise ConfigError(f"jump_m and jump_rad must be positive, got {self.jump_m!r}, {self.jump_rad!r}")
        if self.max_scans is not None and self.max_scans < 1:
            raise ConfigError(f"max_scans must be >= 1, got {self.max_scans!r}")
        if self.mcl is not None and not isinstance(self.mcl, MCLConfig):
            raise ConfigError("mcl must be an MCLConfig")
        if self.beam_model not in BEAM_MODEL_CHOICES:
            raise ConfigError(f"beam_model must be one of {', '.join(BEAM_MODEL_CHOICES)}, got {self.beam_model!r}")
        if self.temperature is not None and not (self.temperature > 0.0 and math.isfinite(self.temperature)):
            raise ConfigError(f"temperature must be a positive number, got {self.temperature!r}")
        if self.resolved_beam_model() == "product" and self.mcl is not None and self.mcl.recovery:
            if self.floor is False:
                raise ConfigError("the product beam model without floor gives relative scores: turn MCL recovery off")

    def resolved_beam_model(self) -> str:
        """``beam_model`` with ``"auto"`` resolved: ``product`` tracking, ``amcl`` global."""
        if self.beam_model != "auto":
            return self.beam_model
        return "amcl" if self.global_init else "product"


def default_mcl_config(
    particles: int,
    odom_noise: tuple[float, float] | None = (0.1, 0.1),
    global_init: bool = False,
    beam_model: str = "product",
    resolution: float = 0.05,
    every_scan: bool | None = None,
    **overrides,
) -> MCLConfig:
    """Filter parameters for log runs.

    The motion model's variances are those of the added noise
    (``alpha1 = s_r**2``, ``alpha3 = s_t**2``, at least 0.01 each), plus
    small cross terms (``alpha2 = alpha4 = 0.0005``) for the reference
    poses' own errors. ``odom_noise=None`` means a raw log's own odometry,
    whose noise is unknown: ``alphas = (0.1, 0.01, 0.1, 0.01)`` (about 30 %
    of each motion component, 0.1 rad of heading per metre). With
    ``every_scan`` (default: for the corrected logs, which keep one scan per
    0.1 - 1 m of travel) every scan is weighed (``update_min_d =
    update_min_a = 0``); otherwise AMCL's 0.25 m / 0.2 rad hold, so that a
    robot standing still (the raw logs scan at 5 Hz) does not weigh the same
    view over and over and deplete its particles. With the ``product`` beam
    model the sensor model is sharp (``sigma_hit`` the larger of 5 cm and
    the map ``resolution``, ``z_hit`` 0.95) and uses up to 180 beams; with
    ``amcl`` the AMCL defaults hold (90 beams). Augmented-MCL recovery is on for global initialisation only.
    """
    if beam_model not in BEAM_MODELS:
        raise ConfigError(f"beam_model must be one of {', '.join(BEAM_MODELS)}, got {beam_model!r}")
    if odom_noise is None:
        alphas: tuple[float, ...] = RAW_ODOMETRY_ALPHAS
    else:
        s_t, s_r = (float(v) for v in odom_noise)
        alphas = (max(s_r**2, 0.01), 0.0005, max(s_t**2, 0.01), 0.0005)
    if every_scan is None:
        every_scan = odom_noise is not None
    kw: dict = dict(
        particles=int(particles),
        alphas=alphas,
        max_beams=90,
        resample_ess_ratio=0.5,
    )
    if every_scan:
        kw.update(update_min_d=0.0, update_min_a=0.0)
    if beam_model == "product":
        kw.update(max_beams=180, sigma_hit=max(0.05, float(resolution)), z_hit=0.95, z_rand=0.05)
    if not global_init:
        kw.update(recovery_alpha_slow=0.0, recovery_alpha_fast=0.0)
    kw.update(overrides)
    return MCLConfig(**kw)


@dataclass
class LogLocalization:
    """The outcome of :func:`localize_log`.

    Attributes
    ----------
    t
        ``(S,)`` scan times [s] as the log writes them.
    estimate
        ``(S, 3)`` filter estimate ``T_map_base`` after each scan.
    reference
        ``(S, 3)`` reference poses, or None (raw log).
    error_m, error_rad
        ``(S,)`` position [m] and heading [rad] error, or None.
    fit
        ``(S,)`` scan-to-map fit at the estimate.
    updated
        ``(S,)`` whether the filter weighed the scan.
    converged
        ``(S,)`` the filter's own convergence flag.
    update_ms
        ``(S,)`` wall time [ms] of the filter step.
    jumps
        Scans ``j`` after which the estimate jumped (:func:`estimate_jumps`).
    summary
        JSON-ready figures (see :func:`localize_log`).
    """

    t: np.ndarray
    estimate: np.ndarray
    reference: np.ndarray | None
    error_m: np.ndarray | None
    error_rad: np.ndarray | None
    fit: np.ndarray
    updated: np.ndarray
    converged: np.ndarray
    update_ms: np.ndarray
    odometry: np.ndarray
    attainable: np.ndarray | None = None
    jumps: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    summary: dict = field(default_factory=dict)

    def records(self) -> list[dict]:
        """One JSON-ready record per scan."""
        out = []
        for i in range(self.t.size):
            r = {
                "scan": i,
                "t": float(self.t[i]),
                "estimate": [float(v) for v in self.estimate[i]],
                "fit": None if not np.isfinite(self.fit[i]) else float(self.fit[i]),
                "updated": bool(self.updated[i]),
                "converged": bool(self.converged[i]),
                "update_ms": float(self.update_ms[i]),
            }
            if self.attainable is not None and np.isfinite(self.attainable[i]):
                r["attainable_fit"] = float(self.attainable[i])
            if self.reference is not None and np.all(np.isfinite(self.reference[i])):
                r["reference"] = [float(v) for v in self.reference[i]]
                r["error_m"] = float(self.error_m[i])
                r["error_rad"] = float(self.error_rad[i])
            out.append(r)
        return out

    def to_dict(self) -> dict:
        """``{"summary": ..., "scans": [...]}``."""
        return {"summary": self.summary, "scans": self.records()}


def running_median(x: np.ndarray, window: int) -> np.ndarray:
    """Trailing running median over ``window`` samples (NaNs ignored; NaN when all are)."""
    x = np.asarray(x, dtype=np.float64)
    out = np.full(x.shape, np.nan)
    for i in range(x.size):
        w = x[max(0, i - window + 1) : i + 1]
        w = w[np.isfinite(w)]
        if w.size:
            out[i] = float(np.median(w))
    return out


def convergence_index(fit: np.ndarray, threshold: float, window: int) -> int | None:
    """First scan from which the running median of ``fit`` stays ``>= threshold`` to the end, or None."""
    med = running_median(fit, window)
    ok = np.isfinite(med) & (med >= threshold)
    # A NaN (no valid beam) neither breaks nor makes convergence.
    ok |= ~np.isfinite(med)
    if ok.size == 0 or not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    k = 0 if bad.size == 0 else int(bad[-1]) + 1
    finite_after = np.isfinite(med[k:])
    if not finite_after.any():
        return None
    return k + int(np.argmax(finite_after))


def error_convergence_index(err: np.ndarray, limit: float) -> int | None:
    """First scored scan (finite ``err``) after which every scored error is at most ``limit`` [m].

    None when the last scored scan's error is above it, or no scan is scored.
    """
    err = np.asarray(err, dtype=np.float64)
    scored = np.isfinite(err)
    bad = np.flatnonzero(scored & (err > limit))
    start = 0 if bad.size == 0 else int(bad[-1]) + 1
    after = np.flatnonzero(scored[start:])
    return None if after.size == 0 else start + int(after[0])


def estimate_jumps(estimate, odometry, jump_m: float = 0.5, jump_rad: float = 0.3) -> np.ndarray:
    """Indices ``j`` where the estimate jumps between scans ``j`` and ``j + 1``.

    Between two scans the estimate should move as the odometry did, up to
    the corrections a tracking filter makes; a step whose increment (seen
    from the earlier pose) differs from the odometry's by more than
    ``jump_m`` in position or ``jump_rad`` in heading is the filter moving to
    another hypothesis.
    """
    E = np.asarray(estimate, dtype=np.float64)
    O = np.asarray(odometry, dtype=np.float64)
    if E.shape[0] < 2:
        return np.zeros(0, dtype=np.int64)
    de = relative(E[:-1], E[1:])
    do = relative(O[:-1], O[1:])
    dd = np.hypot(de[:, 0] - do[:, 0], de[:, 1] - do[:, 1])
    da = np.abs(wrap_angle(de[:, 2] - do[:, 2]))
    return np.flatnonzero((dd > jump_m) | (da > jump_rad)).astype(np.int64)


def converged_from(fit: np.ndarray, threshold: float, window: int, jumps: np.ndarray, genuine=None) -> int | None:
    """:func:`convergence_index`, moved past the last of ``jumps`` (see :func:`estimate_jumps`).

    With ``genuine`` (the unadjusted fit, when ``fit`` excuses some scans),
    the result is moved on to the first scan whose running median of
    ``genuine`` itself reaches the threshold: excused scans alone never
    make convergence.
    """
    k = convergence_index(fit, threshold, window)
    if k is None:
        return None
    if len(jumps):
        k = max(k, int(jumps[-1]) + 1)
    if genuine is not None:
        med = running_median(genuine, window)
        ok = np.flatnonzero(np.isfinite(med) & (med >= threshold))
        ok = ok[ok >= k]
        if ok.size == 0:
            return None
        k = int(ok[0])
    return k if k < len(fit) else None


def _first_run_within(err: np.ndarray, bound: float, window: int) -> int | None:
    """First index that starts ``window`` consecutive scored (finite) errors ``<= bound``, or None."""
    idx = np.flatnonzero(np.isfinite(err))
    ok = err[idx] <= bound
    w = max(1, min(int(window), idx.size))
    if idx.size == 0:
        return None
    run = np.convolve(ok.astype(np.int64), np.ones(w, dtype=np.int64), mode="valid")
    hit = np.flatnonzero(run == w)
    return int(idx[hit[0]]) if hit.size else None


def _stats(x: np.ndarray) -> dict:
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"median": None, "p95": None, "max": None, "mean": None}
    return {
        "median": float(np.median(x)),
        "p95": float(np.percentile(x, 95)),
        "max": float(x.max()),
        "mean": float(x.mean()),
    }


@dataclass(frozen=True, eq=False)
class LogStep:
    """What an observer of :func:`localize_log` sees after each scan: its index, the run's clock
    ``t`` [s from the first scan], the scan, the estimate ``T_map_base`` ``(3,)``, the particles
    ``(N, 3)`` (the filter's own array: read, never change) and the reference pose or None."""

    index: int
    t: float
    scan: LaserScan
    estimate: np.ndarray
    particles: np.ndarray
    reference: np.ndarray | None


def localize_log(
    log,
    grid: OccupancyGrid,
    config: LogLocalizeConfig | None = None,
    seed: int = 0,
    progress: Callable[[int, int], None] | None = None,
    observer: Callable[[LogStep], None] | None = None,
) -> LogLocalization:
    """Run MCL over ``log`` on ``grid``.

    Parameters
    ----------
    log
        A :class:`~toponav.io.logs.RobotLog`.
    grid
        The map, in the frame of the log's reference poses (corrected logs) or
        any frame (raw logs, which need ``global_init`` or ``init_pose``).
    config
        Run parameters.
    seed
        Seeds the odometry noise and the filter (independent streams).
    progress
        Called as ``progress(scans_done, scans_total)``.
    observer
        Called with a :class:`LogStep` after each scan (a Rerun recorder, say); it draws no
        random number, so the results are the same with or without one.

    Returns
    -------
    LogLocalization
        Per-scan series and a summary with ``median_error_m``, ``p95_error_m``,
        ``max_error_m``, ``median_error_rad``, ``p95_error_rad``, ``diverged``, ``failed``,
        ``scans``, ``updates``, ``time_per_update_ms`` (mean wall time of the
        steps that weighed a scan), ``fit_median``, ``fit_p05``, ``fit_converged``,
        ``convergence_scan``, ``convergence_time_s`` (log time from the first
        scan to the scan from which the fit stays at or above the threshold
        and after the estimate's last jump), ``estimate_jumps``,
        ``last_jump_s``, and with ``attainable_search`` the same against the attainable fit
        (``fit_converged_attainable``, ``convergence_time_attainable_s``,
        ``scans_map_limited``). ``fit_converged`` is a fit test only: the scans
        fit the map at the estimate, not that the estimate is right.
        ``diverged`` needs a reference (None on a raw log) and is strict: an
        error above ``diverge_m`` after the filter found the robot, the first
        of ``fit_window`` consecutive scored errors within it
        (``first_within_diverge_scan``; never found also counts). With a
        reference and global initialisation, the error statistics count from
        the scan after which every scored error stays within ``diverge_m``
        (``converged_error``, ``convergence_time_error_s``,
        ``errors_from_scan``). ``failed`` is what ``toponav log localize``
        exits 1 on: ``diverged`` when tracking with a reference, no
        ``converged_error`` scan with global initialisation and a reference,
        and on a raw log no fit convergence (against the attainable fit when
        it was searched).
    """
    config = config or LogLocalizeConfig()
    if config.max_scans is not None:
        log = log.head(config.max_scans)
    n = len(log)
    if n == 0:
        raise ConfigError("the log holds no scan")
    ss = np.random.SeedSequence(seed)
    rng_odom, rng_filter = (np.random.default_rng(s) for s in ss.spawn(2))
    ref = log.reference
    # A reference with gaps (attached from another log), or beside the robot's own odometry (a bag),
    # scores a run on the log's own odometry; only a corrected log's odometry is made from its reference.
    partial = ref is not None and not bool(np.all(np.isfinite(ref)))
    raw = bool(getattr(log, "raw_odometry", False))
    if ref is not None and not partial and not raw:
        if config.odom_model == "drift":
            dr = config.odom_drift
            odom = drift_odometry(ref, dr, rng_odom)
            # The motion model's relative noise equivalent to the drift over a metre.
            noise = (math.hypot(dr.along, dr.lateral), max(dr.rotation, math.hypot(dr.heading, dr.heading_bias)))
        else:
            odom = increment_noise_odometry(ref, config.odom_noise[0], config.odom_noise[1], rng_odom)
            noise = tuple(config.odom_noise)
    else:
        if partial and not config.global_init and config.init_pose is None:
            # Start at the first scan with a reference pose.
            log = log.subset(int(np.flatnonzero(np.all(np.isfinite(ref), axis=1))[0]))
            ref = log.reference
            n = len(log)
        odom = np.asarray(log.odom, dtype=np.float64)
        noise = (0.0, 0.0)
        if not config.global_init and config.init_pose is None and ref is None:
            raise ConfigError(
                "this log has no reference pose to start from: use global initialisation or give an initial pose"
            )
    own_odometry = ref is None or partial or raw
    beam_model = config.resolved_beam_model()
    mcl_cfg = config.mcl or default_mcl_config(
        config.particles,
        None if own_odometry else noise,
        config.global_init,
        beam_model,
        grid.resolution,
    )
    temperature = config.temperature
    if temperature is None:
        tracking = not own_odometry and not config.global_init
        temperature = TRACKING_TEMPERATURE if tracking else GLOBAL_TEMPERATURE
    if beam_model == "product":
        floor = mcl_cfg.recovery if config.floor is None else config.floor
        if mcl_cfg.recovery and not floor:
            raise ConfigError("the product beam model without floor gives relative scores: turn recovery off")
        mcl_cfg = replace(mcl_cfg, sensor_model="likelihood_field_product", temperature=temperature, floor=floor)
    mcl = MonteCarloLocalizer(grid, mcl_cfg, rng_filter)
    fitter = ScanFit(grid, config.fit_radius_cells, mcl.field)

    reloc = None
    if config.global_init and config.global_match:
        from toponav.localization.relocalize import RelocalizeConfig, Relocalizer

        policy = RelocalizeConfig(
            global_particles=mcl_cfg.particles,
            reseed_particles=mcl_cfg.particles,
            tracking_particles=mcl_cfg.particles,
        )
        reloc = Relocalizer(mcl, policy)
        reloc.start_global(0.0)
    elif config.global_init:
        mcl.init_global()
    else:
        start = np.asarray(config.init_pose if config.init_pose is not None else ref[0], dtype=np.float64)
        mcl.init_pose(start, np.asarray(config.init_std, dtype=np.float64))

    est = np.empty((n, 3))
    fit = np.full(n, np.nan)
    updated = np.zeros(n, dtype=bool)
    conv = np.zeros(n, dtype=bool)
    ms = np.zeros(n)
    clock = np.maximum.accumulate(np.asarray(log.t[:n], dtype=np.float64) - float(log.t[0])) if n else np.zeros(0)
    for i, scan in enumerate(log.scans):
        t0 = time.perf_counter()
        if reloc is not None:
            updated[i] = reloc.update(float(clock[i]), odom[i], scan)
        else:
            updated[i] = mcl.update(odom[i], scan)
        est[i] = mcl.estimate()
        ms[i] = 1e3 * (time.perf_counter() - t0)
        conv[i] = mcl.converged()
        fit[i] = fitter(est[i], scan)
        if observer is not None:
            observer(LogStep(i, float(clock[i]), scan, est[i].copy(), mcl.particles,
                             None if ref is None else ref[i].copy()))  # fmt: skip
        if progress is not None:
            progress(i + 1, n)

    res = LogLocalization(
        t=np.asarray(log.t[:n], dtype=np.float64).copy(),
        estimate=est,
        reference=None if ref is None else ref[:n].copy(),
        error_m=None,
        error_rad=None,
        fit=fit,
        updated=updated,
        converged=conv,
        update_ms=ms,
        odometry=odom[:n].copy(),
    )
    thr = config.fit_threshold
    jumps = estimate_jumps(est, odom[:n], config.jump_m, config.jump_rad)
    res.jumps = jumps
    k = converged_from(fit, thr, config.fit_window, jumps)
    k_att = k
    if config.attainable_search:
        att = np.full(n, np.nan)
        for i in np.flatnonzero(np.isfinite(fit) & (fit < thr)):
            att[i] = max(fit[i], fitter.best_nearby(est[i], log.scans[i]))
        res.attainable = att
        # Where the map allows less than the threshold, ask for what it allows.
        need = np.minimum(att, thr) - config.attainable_tol
        adjusted = np.where(np.isfinite(att) & (fit >= need), thr, fit)
        k_att = converged_from(adjusted, thr, config.fit_window, jumps, genuine=fit)
    summary: dict = {
        "log": getattr(log.report, "path", ""),
        "scans": int(n),
        "updates": int(updated.sum()),
        "particles": int(mcl_cfg.particles),
        "global": bool(config.global_init),
        "global_match": reloc is not None,
        "relocalize_events": [] if reloc is None else [(float(e.t), e.kind) for e in reloc.events],
        "beam_model": beam_model,
        "temperature": float(temperature) if beam_model == "product" else None,
        "floor": bool(floor) if beam_model == "product" else None,
        "scans_not_weighed": int(getattr(mcl.sensor_model, "n_gated", 0)),
        "odom_noise": list(noise),
        "odom_model": None if own_odometry else config.odom_model,
        "odom_drift": config.odom_drift.as_list() if not own_odometry and config.odom_model == "drift" else None,
        "odometry": "log"
        if own_odometry
        else (
            "synthetic (reference + drift per metre)"
            if config.odom_model == "drift"
            else "synthetic (reference + per-increment relative noise)"
        ),
        "reference_scans": 0 if ref is None else int(np.count_nonzero(np.all(np.isfinite(ref), axis=1))),
        "seed": int(seed),
        "time_per_update_ms": float(ms[updated].mean()) if updated.any() else None,
        "time_per_scan_ms": float(ms.mean()),
        "fit_median": _stats(fit)["median"],
        "fit_p05": float(np.nanpercentile(fit, 5)) if np.isfinite(fit).any() else None,
        "fit_radius_cells": float(config.fit_radius_cells),
        "fit_threshold": float(config.fit_threshold),
        "fit_window": int(config.fit_window),
        "jump_m": float(config.jump_m),
        "jump_rad": float(config.jump_rad),
        "estimate_jumps": int(jumps.size),
        "last_jump_s": float(res.t[int(jumps[-1]) + 1] - res.t[0]) if jumps.size else None,
        "fit_converged": k is not None,
        "convergence_scan": k,
        "convergence_time_s": None if k is None else float(res.t[k] - res.t[0]),
        "filter_converged_end": bool(conv[-1]),
        "first_filter_converged_s": float(res.t[int(np.argmax(conv))] - res.t[0]) if conv.any() else None,
        "scans_below_fit_threshold": int(np.count_nonzero(np.isfinite(fit) & (fit < thr))),
        "mcl": asdict(mcl_cfg),
    }
    if config.attainable_search:
        att = res.attainable
        summary.update(
            scans_map_limited=int(np.count_nonzero(np.isfinite(att) & (att < thr))),
            fit_converged_attainable=k_att is not None,
            convergence_scan_attainable=k_att,
            convergence_time_attainable_s=None if k_att is None else float(res.t[k_att] - res.t[0]),
        )
    if ref is not None:
        err = np.hypot(est[:, 0] - ref[:n, 0], est[:, 1] - ref[:n, 1])
        erad = np.abs(wrap_angle(est[:, 2] - ref[:n, 2]))
        res.error_m, res.error_rad = err, erad
        # With global initialisation, errors count from the scan after which every scored error stays
        # within diverge_m: the reference says when the filter found the robot, whatever the fit says.
        k_err = error_convergence_index(err, config.diverge_m)
        start_i = (n if k_err is None else k_err) if config.global_init else 0
        # Strict: diverged once an error exceeds diverge_m after the filter first found the robot, the
        # first scan of fit_window consecutive scored errors within diverge_m (from the start when
        # tracking); never found counts as diverged too.
        first_in = _first_run_within(err, config.diverge_m, config.fit_window)
        later = err[first_in:] if first_in is not None else err[:0]
        diverged = first_in is None or bool(np.any(later[np.isfinite(later)] > config.diverge_m))
        e, a = _stats(err[start_i:]), _stats(erad[start_i:])
        summary.update(
            median_error_m=e["median"],
            p95_error_m=e["p95"],
            max_error_m=e["max"],
            mean_error_m=e["mean"],
            median_error_rad=a["median"],
            p95_error_rad=a["p95"],
            max_error_rad=a["max"],
            errors_from_scan=int(start_i),
            converged_error=k_err is not None,
            convergence_time_error_s=None if k_err is None else float(res.t[k_err] - res.t[0]),
            diverged=diverged,
            first_within_diverge_scan=first_in,
            diverge_m=float(config.diverge_m),
            failed=diverged if not config.global_init else k_err is None,
        )
    else:
        summary.update(
            median_error_m=None,
            p95_error_m=None,
            median_error_rad=None,
            diverged=None,
            failed=k_att is None,
        )
    if k is not None:
        after = fit[k:]
        after = after[np.isfinite(after)]
        summary["fit_after_convergence_median"] = float(np.median(after)) if after.size else None
        summary["fit_after_convergence_min"] = float(after.min()) if after.size else None
        summary["fit_after_convergence_share_ok"] = (
            float(np.mean(after >= config.fit_threshold)) if after.size else None
        )
    res.summary = summary
    return res
