"""Scale-augmented Monte Carlo localization on a sketched map.

The map is a sketch (an :class:`~toponav.maps.grid.OccupancyGrid` in "sketch
metres"); odometry and laser are in true metres. Each particle carries
``(x, y, theta, a, b)``: the pose ``T_map_base`` in the sketch and two local
scale factors [sketch m per true m] along the sketch axes, the map frame
rotated by ``direction`` ``phi`` (the dominant wall direction). With
``R = rot(phi)``, ``S = diag(a, b)`` the local metric is ``M = R S R^T``: a
true displacement ``d`` expressed in the map frame moves the robot by
``M d`` on the sketch. ``theta`` is the heading before that metric: where
``a != b`` the robot's x axis runs along ``M rot(theta) e_x`` on the sketch.

Motion (eq. 6). The odometry increment ``u = (dx, dy, dtheta)`` in the
previous ``base_link`` gets independent zero-mean Gaussian noise per
component, with the AMCL coefficients used as *standard-deviation* factors
(not variances as in :mod:`~toponav.localization.motion`)::

    sd_trans = alpha3 |d| + alpha4 |dtheta|   (on dx and on dy)
    sd_rot   = alpha1 |dtheta| + alpha2 |d|

then ``(x, y) += M rot(theta) (dx, dy)`` with the scales before the step,
``theta += dtheta``, and the scales take one multiplicative Gamma step per
filter update, ``a *= eta``, ``b *= zeta``, ``eta, zeta ~ Gamma(1/sigma^2,
sigma^2)`` (mean 1, variance ``sigma^2``, ``sigma = scale_sigma``), clipped to
``[min_scale, max_scale]``.

Observation (eq. 7). Two terms, added in log space:

- likelihood field on the scaled scan ``z'_i = (x, y) + M rot(theta) z_i``:
  ``log pz_i = log(z_hit exp(-d_i^2 / (2 sigma_hit^2)) + z_rand / z_max)``
  with ``d_i`` the distance [sketch m] from ``z'_i`` to the nearest occupied
  sketch cell (clipped at ``max_dist``); an endpoint off the grid or on an
  unknown cell reads the random term ``log(z_rand / z_max)`` alone. The sum
  over the beams is multiplied by ``temperature``: the beams of one scan are
  far from independent, and their plain product makes the weights collapse
  onto a handful of particles at every update;
- Laplace term on virtual scale measurements ``(a', b')`` (eq. 8, see
  :func:`virtual_scales`), raycast on the sketch from the particle with the
  highest weight after the field term: ``log w += -|a' - a| / lambda -
  |b' - b| / nu``. An axis whose virtual measurement is unavailable (too few
  beams facing walls across it, e.g. along a corridor) gets no term.

Defaults and why. ``temperature = 0.2``: starting from a wide cloud
(0.4 m, 0.15 rad) with 60 beams, the first update leaves an effective
sample size of about 17 of 2000 particles (66 at 0.1, 2 at 1.0: collapse);
on synthetic "poor" sketches of a two-room world (8 draws, 10 m drives) it
lost track in 1 draw against 2 at 0.1, and on exactly affine sketches the
tracking error was the same (1-3 cm) for 0.02 to 1.0. ``z_hit = 0.9``,
``z_rand = 0.1``: a beam far from any drawn wall costs at most
``log(0.9 / 0.01 + 1) = 4.5`` nats before tempering, so a few unmapped
obstacles do not veto a particle. ``scale_sigma = 0.03`` per update (one
update per ``update_min_d = 0.05`` m of travel, i.e. about 0.13 relative
spread per metre where nothing measures a scale). ``laplace_scale = 0.1``:
on exactly affine sketches the virtual measurements are within 0.5 % of
the truth, and on a sketch with a different scale per room the Laplace
term cuts the median error of ``a`` from 4.4 % (field term alone) to 1.3 %.
``unobserved_scale_noise = 0.1``: where no virtual measurement sees an axis
(a corridor without a facing wall in range) the field term is nearly flat
along it, and with the full noise the particles' scale does a neutral random
walk that resampling turns into a walk of the estimate (downwards on
average: a Gamma step of mean 1 has its median below 1). Along 20 m of a
synthetic corridor (6 seeds) ``a`` ended at 0.68-0.84 of its last measured
value at 1.0 (the paper's single noise), 0.88-1.02 at 0.3, 0.97-1.02 at 0.1;
on the real-map sketches it fell to ``min_scale`` (docs/sketches.md).
The noise is back to ``scale_sigma`` as soon as the axis is measured again.

Resampling is systematic, when the effective sample size drops below
``resample_ess_ratio * N``. As in :class:`~toponav.localization.mcl.MonteCarloLocalizer`
the filter runs only after ``update_min_d`` / ``update_min_a`` of motion
(the first scan after an initialisation always updates).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from toponav.core.config import nested_config
from toponav.core.errors import ConfigError
from toponav.core.se2 import relative, transform_points, wrap_angle
from toponav.core.types import LaserScan, subsample_beams
from toponav.localization._scale_mcl_kernels import scale_motion
from toponav.localization.confidence import ConfidenceConfig
from toponav.localization.field_scoring import FieldTable, LikelihoodTables, score_field
from toponav.localization.motion import gaussian_poses
from toponav.localization.particle_filter import ParticleFilter
from toponav.localization.sensor_models import ScanObservation
from toponav.maps.distance import LikelihoodField
from toponav.maps.grid import OccupancyGrid
from toponav.maps.raycast import Raycaster

# Wall normals of the measured scan (see _wall_normals): neighbourhood radius [m],
# least spread along the surface and most spread across it (standard deviations [m]).
_NORMAL_RADIUS = 0.3
_NORMAL_BEAMS = 3.5  # the radius spans at least this many beam spacings
_NORMAL_MIN_SPREAD = 0.05
_NORMAL_MAX_THICK = 0.04


@dataclass(frozen=True)
class ScaleMCLConfig:
    """Parameters of :class:`ScaleMCL`.

    Parameters
    ----------
    particles
        Number of particles ``N``.
    max_beams
        Beams used per scan (evenly subsampled, as AMCL).
    sigma_hit
        Standard deviation [sketch m] of the field's hit term.
    z_hit, z_rand
        Mixture weights of the hit and the random term; ``z_rand > 0`` keeps
        every log-likelihood finite.
    max_dist
        Clip distance [sketch m] of the likelihood field.
    alphas
        ``(alpha1, alpha2, alpha3, alpha4)``: rot<-rot, rot<-trans,
        trans<-trans, trans<-rot, as standard-deviation factors (module docstring).
    scale_sigma
        Standard deviation of the multiplicative Gamma noise of each scale per
        ``update_min_d`` of travel (the variance grows with the distance moved,
        so turning on the spot leaves the scales alone).
    unobserved_scale_noise
        Factor on ``scale_sigma`` for an axis the last virtual measurement could
        not see (e.g. along a corridor with no facing wall in range): there
        nothing can correct a drifting scale, so it is held nearly still
        (0.1; 1 is the paper's one noise for both cases, see the module docstring).
    scale_jump_rate, scale_jump_sigma
        A sketch's local scale is not one smooth drift: a person draws each room and corridor with
        its own proportions, so the scale steps where one drawn part meets the next. Each particle's
        scale on an axis jumps, at this rate per metre [1/m] travelled along that axis, by a
        log-normal factor of this standard deviation (0 rate: no jumps, the paper's model). In a
        stretch that shows nothing along the axis the jumped particles spread along it, and the
        first thing that does show (a door, a side corridor, an end wall) keeps those that jumped
        right.
    scale_reversion
        Pull [1/m] of each particle's scale, per metre travelled along its axis, towards the
        sketch's overall scale on that axis (in log space: the mean of every virtual measurement
        so far, the initial scales before one). Where the drawing and the world disagree (clutter
        the sketch leaves out), the field term can favour particles that move too little and hold
        them at a spot that fits; the pull keeps an axis no measurement sees near the scale the
        rest of the drawing has. 0: no pull (the paper's martingale).
    laplace_scale
        ``(lambda, nu)``: scale parameters of the Laplace terms on ``a`` and ``b``.
    temperature
        Factor on the field's summed log-likelihood.
    min_scale, max_scale
        Range the scales are clipped to [sketch m per true m].
    update_min_d, update_min_a
        Motion [m], [rad] since the last filter update before the next one.
    init_scale_std
        Relative spread of the initial scales around ``(a0, b0)`` (Gamma,
        mean 1, standard deviation ``init_scale_std``).
    resample_ess_ratio
        Resample when the effective sample size drops below this fraction of ``N``.
    min_projection
        Smallest ``|z_a|`` / ``|z_b|`` [true m] of a beam used in eq. 8.
    max_normal_angle
        Largest angle [rad] between a beam's wall normal and a sketch axis for
        the beam to count in that axis' eq. 8 (see :func:`virtual_scales`);
        None uses every beam, as the paper's eq. 8 does.
    min_axis_beams
        Fewest usable beams for a virtual measurement on one axis.
    virtual_iterations
        Cast-and-solve rounds of each virtual measurement, starting from the
        best particle's scales (the initial scales take three, from 1).
    virtual_max_beams
        Beams (evenly subsampled) raycast for a virtual measurement.
    virtual_min_fit
        Share of the scaled scan's endpoints (at the best particle) that must lie within the
        confidence's ``fit_tolerance`` of the drawing for its virtual measurement to be used: raytraced
        from a pose where the scan does not fit, eq. 8 measures the scale of somewhere else and its
        Laplace term, far stronger than the tempered field, drags every particle's scale after it.
        0 uses every measurement, as the paper does.
    confidence
        Thresholds of the filter's verdict on itself, :attr:`ScaleMCL.state`
        (see :class:`~toponav.localization.confidence.ConfidenceConfig`): the
        scan fit is that of the *scaled* scan at the estimate, the spread the
        posterior's major positional standard deviation [sketch m].
    """

    particles: int = 2000
    max_beams: int = 60
    sigma_hit: float = 0.2
    z_hit: float = 0.9
    z_rand: float = 0.1
    max_dist: float = 2.0
    alphas: tuple[float, float, float, float] = (0.1, 0.05, 0.1, 0.05)
    scale_sigma: float = 0.03
    unobserved_scale_noise: float = 0.1
    scale_jump_rate: float = 0.0
    scale_jump_sigma: float = 0.2
    scale_reversion: float = 0.0
    laplace_scale: tuple[float, float] = (0.1, 0.1)
    temperature: float = 0.2
    min_scale: float = 0.4
    max_scale: float = 2.5
    update_min_d: float = 0.05
    update_min_a: float = 0.05
    init_scale_std: float = 0.1
    resample_ess_ratio: float = 0.5
    min_projection: float = 0.3
    max_normal_angle: float | None = 0.35
    min_axis_beams: int = 5
    virtual_iterations: int = 1
    virtual_max_beams: int = 60
    virtual_min_fit: float = 0.0
    confidence: ConfidenceConfig = ConfidenceConfig()

    def __post_init__(self) -> None:
        nested_config(self, "confidence", ConfidenceConfig)
        for name in ("particles", "max_beams", "min_axis_beams", "virtual_iterations", "virtual_max_beams"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or v < 1:
                raise ConfigError(f"{name} must be an integer >= 1, got {v!r}")
            object.__setattr__(self, name, int(v))
        for name in ("sigma_hit", "z_rand", "max_dist", "temperature", "min_scale", "max_scale"):
            v = getattr(self, name)
            if not (v > 0.0 and np.isfinite(v)):
                raise ConfigError(f"{name} must be a positive number, got {v!r}")
        for name in (
            "z_hit", "virtual_min_fit", "scale_sigma", "unobserved_scale_noise", "scale_jump_rate", "scale_jump_sigma",
            "scale_reversion", "update_min_d", "update_min_a", "init_scale_std",
            "min_projection",
        ):  # fmt: skip
            v = getattr(self, name)
            if not (v >= 0.0 and np.isfinite(v)):
                raise ConfigError(f"{name} must be a non-negative number, got {v!r}")
        alphas = tuple(float(a) for a in self.alphas)
        if len(alphas) != 4 or any(not (a >= 0.0 and np.isfinite(a)) for a in alphas):
            raise ConfigError(f"alphas must be four non-negative numbers, got {self.alphas!r}")
        object.__setattr__(self, "alphas", alphas)
        lap = tuple(float(v) for v in self.laplace_scale)
        if len(lap) != 2 or any(not (v > 0.0) for v in lap):
            raise ConfigError(f"laplace_scale must be two positive numbers (or inf), got {self.laplace_scale!r}")
        object.__setattr__(self, "laplace_scale", lap)
        if not self.min_scale < self.max_scale:
            raise ConfigError(f"min_scale ({self.min_scale}) must be below max_scale ({self.max_scale})")
        if not 0.0 <= self.resample_ess_ratio <= 1.0:
            raise ConfigError(f"resample_ess_ratio must be in [0, 1], got {self.resample_ess_ratio!r}")
        a = self.max_normal_angle
        if a is not None and not (0.0 < a <= math.pi / 2):
            raise ConfigError(f"max_normal_angle must be in (0, pi/2] or None, got {a!r}")


def _metric(a: float, b: float, direction: float) -> np.ndarray:
    """``(2, 2)`` ``M = R S R^T``."""
    c, s = math.cos(direction), math.sin(direction)
    R = np.array([[c, -s], [s, c]])
    return R @ np.diag([a, b]) @ R.T


def scale_scan(points_base, pose, a: float, b: float, direction: float) -> np.ndarray:
    """The scaled scan ``z' = (x, y) + M rot(theta) z`` in the map frame.

    Parameters
    ----------
    points_base
        ``(N, 2)`` beam endpoints [true m] in ``base_link``.
    pose
        ``(3,)`` ``T_map_base`` ``(x, y, theta)`` on the sketch.
    a, b
        Scales [sketch m per true m] along the sketch axes.
    direction
        Angle ``phi`` [rad] of the sketch's ``a`` axis in the map frame.

    Returns
    -------
    numpy.ndarray
        ``(N, 2)`` endpoints [sketch m] in the map frame.
    """
    p = np.asarray(points_base, dtype=np.float64).reshape(-1, 2)
    q = np.asarray(pose, dtype=np.float64).reshape(-1)
    if q.shape != (3,):
        raise ValueError(f"pose must be (3,), got shape {q.shape}")
    c, s = math.cos(q[2]), math.sin(q[2])
    K = _metric(float(a), float(b), float(direction)) @ np.array([[c, -s], [s, c]])
    return q[:2] + p @ K.T


def _wall_normals(pts: np.ndarray, ok: np.ndarray, sel: np.ndarray, radius, window: int) -> np.ndarray:
    """Unit normals ``(len(sel), 2)`` of the surface around the endpoints ``pts[sel]``; NaN where unsure.

    A normal is the minor axis of the endpoints of the neighbouring beams
    (up to ``window`` on each side) within ``radius`` [m] (scalar or one per
    endpoint) of the endpoint, kept when they are at least four, spread along
    the surface and nearly collinear.
    """
    n = pts.shape[0]
    offs = np.arange(-window, window + 1)
    nb = sel[:, None] + offs[None, :]
    inside = (nb >= 0) & (nb < n)
    nb = np.clip(nb, 0, n - 1)
    use = inside & ok[nb] & ok[sel][:, None]
    q = np.where(use[..., None], pts[nb], 0.0)
    d = q - pts[sel][:, None, :]
    rad = np.broadcast_to(np.asarray(radius, dtype=np.float64), sel.shape)
    use &= np.einsum("ijk,ijk->ij", d, d) <= (rad * rad)[:, None]
    cnt = use.sum(axis=1)
    w = use.astype(np.float64)
    safe = np.maximum(cnt, 1)[:, None]
    mean = (q * w[..., None]).sum(axis=1) / safe
    e = (q - mean[:, None, :]) * w[..., None]
    sxx = (e[..., 0] ** 2).sum(axis=1) / safe[:, 0]
    syy = (e[..., 1] ** 2).sum(axis=1) / safe[:, 0]
    sxy = (e[..., 0] * e[..., 1]).sum(axis=1) / safe[:, 0]
    # Eigen-decomposition of [[sxx, sxy], [sxy, syy]]: the major axis is at angle t.
    t = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)
    tr = 0.5 * (sxx + syy)
    det = np.sqrt(np.maximum(0.25 * (sxx - syy) ** 2 + sxy**2, 0.0))
    lam_max, lam_min = tr + det, tr - det
    # Spread along the surface, thin across it (range noise of a few cm), not a corner.
    good = (
        (cnt >= 4) & (lam_max >= _NORMAL_MIN_SPREAD**2) & (lam_min <= np.minimum(_NORMAL_MAX_THICK**2, 0.25 * lam_max))
    )
    normals = np.column_stack([-np.sin(t), np.cos(t)])
    normals[~good] = np.nan
    return normals


def virtual_scales(
    raycaster: Raycaster,
    pose,
    scan: LaserScan,
    direction: float,
    *,
    min_projection: float = 0.3,
    beams=None,
    scales: tuple[float, float] = (1.0, 1.0),
    iterations: int = 3,
    max_normal_angle: float | None = 0.35,
    min_beams: int = 5,
    scale_range: tuple[float, float] = (0.4, 2.5),
) -> tuple[float | None, float | None]:
    """Virtual scale measurements ``(a', b')`` at one sketch pose (eq. 8).

    The sketch is raycast from ``pose``; ``p_i`` is a raycast endpoint
    relative to the robot position, ``z_i`` the measured endpoint rotated into
    the map frame (``rot(theta) z_i``). Both are projected on the sketch axes
    and eq. 8 is solved per axis: ``A = sum(p_ai z_ai) / sum(z_ai^2)``,
    likewise ``B``.

    Two choices make the solution exact on a sketch that is the world under a
    constant metric ``M = R diag(a, b) R^T`` (and robust on one that is not):

    - each ray is cast along the *scaled* beam, the direction of
      ``M_g rot(theta) z_i`` with ``M_g`` from the current guess of the
      scales, so that it hits the drawn counterpart of the wall the beam hit
      (a ray cast along the beam's own heading passes a corner on the other
      side when ``a != b``); the guess starts at ``scales`` and is replaced by
      the solution ``iterations`` times (an axis without a solution keeps its
      guess). A beam hitting a wall across axis ``a`` then has
      ``p_ai / z_ai = a`` whatever the guess;
    - a beam counts for axis ``a`` only when the wall it hits faces that axis:
      the normal of the measured surface (fitted to the endpoints of the
      neighbouring beams) lies within ``max_normal_angle`` of ``e_a``. A beam
      hitting a wall along ``e_a`` measures ``b a_g / b_g`` on axis ``a``, and
      the plain eq. 8 (``max_normal_angle=None``) mixes those in.

    The rays go through :meth:`Raycaster.cast <toponav.maps.raycast.Raycaster.cast>`
    from the laser position ``(x, y) + M_g rot(theta) t_base_laser``. A beam
    counts only when both ranges are real returns (not max range),
    ``|z_ai| >= min_projection`` and ``p_ai / z_ai`` lies within
    ``scale_range``. After each solve, beams whose ratio is more than 20 % off
    the solution are dropped and the axis is solved again.

    Parameters
    ----------
    raycaster
        Raycaster on the sketch.
    pose
        ``(3,)`` ``T_map_base`` on the sketch.
    scan
        The scan [true m].
    direction
        Angle ``phi`` [rad] of the sketch's ``a`` axis in the map frame.
    min_projection
        Smallest usable projection [true m].
    beams
        Indices of the beams to use; default all.
    scales
        First guess ``(a, b)`` of the scales for the ray directions.
    iterations
        Number of cast-and-solve rounds (>= 1).
    max_normal_angle
        See above [rad]; None disables the normal test.
    min_beams
        Fewest usable beams for an axis to get a measurement.
    scale_range
        ``(min, max)`` plausible ratio; also sets the raycast range
        (``range_max * max``).

    Returns
    -------
    tuple
        ``(a', b')``; None for an axis with fewer than ``min_beams`` usable beams.
    """
    q = np.asarray(pose, dtype=np.float64).reshape(-1)
    if q.shape != (3,) or not np.all(np.isfinite(q)):
        raise ValueError(f"pose must be a finite (3,) pose, got {pose!r}")
    lo, hi = (float(v) for v in scale_range)
    if not 0.0 < lo < hi:
        raise ConfigError(f"scale_range must be 0 < min < max, got {scale_range!r}")
    guess = [float(v) for v in scales]
    if len(guess) != 2 or not all(v > 0.0 and np.isfinite(v) for v in guess):
        raise ConfigError(f"scales must be two positive numbers, got {scales!r}")
    if int(iterations) < 1:
        raise ConfigError(f"iterations must be >= 1, got {iterations!r}")
    r = np.asarray(scan.ranges, dtype=np.float64)
    ang = np.asarray(scan.angles, dtype=np.float64)
    n = r.size
    sel = np.arange(n) if beams is None else np.asarray(beams, dtype=np.int64).reshape(-1)
    if sel.size == 0:
        return None, None
    ok = scan.valid()
    rr = np.where(ok, r, 0.0)
    t_bl = np.asarray(scan.T_base_laser, dtype=np.float64)
    z_base = transform_points(t_bl, np.stack([rr * np.cos(ang), rr * np.sin(ang)], -1))
    c, s = math.cos(q[2]), math.sin(q[2])
    rot = np.array([[c, -s], [s, c]])
    z_map = z_base[sel] @ rot.T
    lb_map = rot @ t_bl[:2]  # laser position relative to the robot, before scaling
    cp, sp = math.cos(direction), math.sin(direction)
    axes = np.array([[cp, sp], [-sp, cp]])  # rows: e_a, e_b
    za = z_map @ axes.T  # (M, 2) projections on the sketch axes
    facing = np.ones((sel.size, 2), dtype=bool)
    if max_normal_angle is not None:
        dang = float(np.median(np.abs(np.diff(ang)))) if n > 1 else 0.01
        # The neighbourhood grows with the range, so that far walls keep a few beams in it.
        radius = np.maximum(_NORMAL_RADIUS, _NORMAL_BEAMS * rr[sel] * dang)
        window = int(np.clip(np.ceil(_NORMAL_RADIUS / 0.5 / max(dang, 1e-6)), math.ceil(_NORMAL_BEAMS) + 1, 20))
        nrm = _wall_normals(z_base, ok, sel, radius, window) @ rot.T @ axes.T
        with np.errstate(invalid="ignore"):
            facing = np.abs(nrm) >= math.cos(max_normal_angle)
    base_ok = ok[sel] & (np.linalg.norm(z_map, axis=1) > 0.0)
    max_r = float(scan.range_max) * hi
    out: list[float | None] = [None, None]
    for _ in range(int(iterations)):
        Mg = axes.T @ np.diag(guess) @ axes  # R S R^T
        d = z_map @ Mg.T
        org = Mg @ lb_map
        d -= org
        heading = np.arctan2(d[:, 1], d[:, 0])
        rs = raycaster.cast(q[:2] + org, heading, max_r)
        p_map = org + rs[:, None] * np.column_stack([np.cos(heading), np.sin(heading)])
        pa = p_map @ axes.T
        hit = base_ok & np.isfinite(rs) & (rs < max_r) & (rs > 0.0)
        for k in range(2):
            with np.errstate(invalid="ignore", divide="ignore"):
                ratio = pa[:, k] / za[:, k]
            m = hit & facing[:, k] & (np.abs(za[:, k]) >= min_projection) & (ratio >= lo) & (ratio <= hi)
            est = None
            for _trim in range(3):
                if int(m.sum()) < min_beams:
                    est = None
                    break
                est = float(np.dot(pa[m, k], za[m, k]) / np.dot(za[m, k], za[m, k]))
                keep = m & (np.abs(ratio - est) <= 0.2 * est)
                if keep.sum() == m.sum():
                    break
                m = keep
            out[k] = est
            if est is not None:
                guess[k] = min(max(est, lo), hi)
    return out[0], out[1]


def _gamma(rng: np.random.Generator, sigma, n: int) -> np.ndarray:
    """``(n, 2)`` Gamma draws with mean 1 and standard deviation ``sigma`` (one, or one per axis)."""
    sig = np.broadcast_to(np.asarray(sigma, dtype=np.float64), (2,))
    out = np.ones((n, 2))
    for k in range(2):
        if sig[k] > 0.0:
            v = sig[k] * sig[k]
            out[:, k] = rng.gamma(1.0 / v, v, size=n)
    return out


@dataclass
class ScaleMemory:
    """What the sketch filter's models share between updates.

    Attributes
    ----------
    virtual
        The last virtual scale measurement ``(a', b')`` (None on an axis without one).
    log_scale_sum, scale_count
        ``(2,)`` sum of the log of the initial scales and of every virtual
        measurement since, and their number: the sketch's overall scale per
        axis that ``scale_reversion`` pulls towards.
    """

    virtual: tuple[float | None, float | None] = (None, None)
    log_scale_sum: np.ndarray = field(default_factory=lambda: np.zeros(2))
    scale_count: np.ndarray = field(default_factory=lambda: np.ones(2))


class ScaleMotion:
    """Eq. 6 as a :class:`~toponav.localization.particle_filter.MotionModel` over ``(N, 5)`` particles.

    The odometry increment moves each particle through its own metric, with
    Gaussian noise per component; the scales take a Gamma step (smaller on an
    axis the last virtual measurement did not see), jump at
    ``scale_jump_rate`` per metre along their axis and are pulled towards the
    sketch's overall scale at ``scale_reversion`` (module docstring).
    """

    def __init__(self, config: ScaleMCLConfig, direction: float, memory: ScaleMemory) -> None:
        self.config = config
        self.direction = float(direction)
        self.memory = memory
        self._ca, self._sa = math.cos(self.direction), math.sin(self.direction)

    def move(self, particles: np.ndarray, odom_from: np.ndarray, odom_to: np.ndarray,
             rng: np.random.Generator) -> np.ndarray:  # fmt: skip
        """The particles after the odometry moved from ``odom_from`` to ``odom_to`` [true m, rad]."""
        d = relative(odom_from, odom_to)
        cfg = self.config
        a1, a2, a3, a4 = cfg.alphas
        trans = math.hypot(d[0], d[1])
        rot = abs(float(d[2]))
        sd_t = a3 * trans + a4 * rot
        sd_r = a1 * rot + a2 * trans
        n = particles.shape[0]
        noise = rng.standard_normal((n, 3)) if (sd_t > 0.0 or sd_r > 0.0) else np.zeros((n, 3))
        travel = min(trans / cfg.update_min_d, 4.0) if cfg.update_min_d > 0.0 else 1.0
        sig = np.full(2, cfg.scale_sigma * math.sqrt(travel))
        for k in range(2):
            if self.memory.virtual[k] is None:
                sig[k] *= cfg.unobserved_scale_noise
        gam = _gamma(rng, sig, n)
        if trans > 0.0 and (cfg.scale_jump_rate > 0.0 or cfg.scale_reversion > 0.0):
            along = self.axis_travel(particles, d)
            if cfg.scale_jump_rate > 0.0:
                gam *= self.jumps(along, rng)
            if cfg.scale_reversion > 0.0:
                log_ref = self.memory.log_scale_sum / self.memory.scale_count
                gam *= np.exp(cfg.scale_reversion * along * (log_ref - np.log(particles[:, 3:5])))
        out = np.empty_like(particles)
        scale_motion(
            particles, float(d[0]), float(d[1]), float(d[2]), sd_t, sd_r, noise, gam,
            self._ca, self._sa, cfg.min_scale, cfg.max_scale, out,
        )  # fmt: skip
        return out

    def axis_travel(self, particles: np.ndarray, d: np.ndarray) -> np.ndarray:
        """``(N, 2)`` length [m] of the motion ``d`` along each particle's two sketch axes."""
        rel = particles[:, 2] - self.direction
        c, s = np.cos(rel), np.sin(rel)
        return np.abs(np.stack([c * d[0] - s * d[1], s * d[0] + c * d[1]], axis=-1))

    def jumps(self, along: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """``(N, 2)`` scale-jump factors for the axis travel ``along`` (1 where a scale does not jump)."""
        cfg = self.config
        n = along.shape[0]
        jump = rng.random((n, 2)) < -np.expm1(-cfg.scale_jump_rate * along)
        out = np.ones((n, 2))
        k = int(np.count_nonzero(jump))
        if k:
            out[jump] = np.exp(cfg.scale_jump_sigma * rng.standard_normal(k))
        return out


class ScaleMeasurement:
    """Eq. 7 as a :class:`~toponav.localization.particle_filter.SensorModel` over ``(N, 5)`` particles.

    ``observe(scan)`` keeps the scan and its end points (``max_beams`` of them,
    :meth:`~toponav.core.types.LaserScan.endpoints`, a
    :class:`~toponav.localization.sensor_models.ScanObservation`); ``weigh`` adds the
    tempered field term, takes a virtual scale measurement from the best
    particle so far (none when the scan fits there worse than
    ``virtual_min_fit``; stored in the shared :class:`ScaleMemory`) and adds the
    Laplace terms, all in log space, and returns ``exp`` of the result
    shifted so that its maximum is 0.
    """

    def __init__(self, grid: OccupancyGrid, config: ScaleMCLConfig, direction: float, memory: ScaleMemory) -> None:
        self.config = config
        self.direction = float(direction)
        self.memory = memory
        self.field = LikelihoodField(grid, config.max_dist)
        self.raycaster = Raycaster(grid, grid.occupied)
        c = config
        # A sketch's unknown cells are outside the drawing: no beam ends there (field_scoring).
        self._tables = LikelihoodTables(self.field, z_hit=c.z_hit, z_rand=c.z_rand, sigma_hit=c.sigma_hit,
                                        unknown="random", unknown_mask=grid.unknown)  # fmt: skip
        # The sketch axes on the grid's own axes (the kernel's frame).
        g = float(grid.geometry.origin[2])
        self._gca, self._gsa = math.cos(self.direction - g), math.sin(self.direction - g)

    def table(self, range_max: float) -> FieldTable:
        """The float64 table of ``log pz`` per cell for one ``range_max`` [m]."""
        return self._tables.get(range_max)

    def metrics(self, particles: np.ndarray) -> np.ndarray:
        """``(N, 2, 2)`` each particle's metric ``M = R diag(a, b) R^T`` on the grid's axes."""
        a, b = particles[:, 3], particles[:, 4]
        ca, sa = self._gca, self._gsa
        m = np.empty((particles.shape[0], 2, 2))
        m[:, 0, 0] = a * ca * ca + b * sa * sa
        m[:, 0, 1] = (a - b) * ca * sa
        m[:, 1, 0] = m[:, 0, 1]
        m[:, 1, 1] = a * sa * sa + b * ca * ca
        return m

    def field_loglik(self, particles, scan: LaserScan, endpoints_base: np.ndarray | None = None) -> np.ndarray:
        """``(N,)`` summed (untempered) field log-likelihood of ``(N, 5)`` particles for ``scan``."""
        p = np.ascontiguousarray(particles, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 5:
            raise ValueError(f"particles must be (N, 5), got shape {p.shape}")
        e = scan.endpoints(self.config.max_beams) if endpoints_base is None else endpoints_base
        return score_field(p, e, self.table(scan.range_max), metric=self.metrics(p), parallel=False)

    def virtual_scales(
        self, pose: np.ndarray, scan: LaserScan, scales=(1.0, 1.0), iterations: int = 3
    ) -> tuple[float | None, float | None]:
        """Eq. 8 at ``pose`` with this filter's settings (:func:`virtual_scales`)."""
        cfg = self.config
        return virtual_scales(
            self.raycaster,
            pose,
            scan,
            self.direction,
            min_projection=cfg.min_projection,
            beams=subsample_beams(np.asarray(scan.ranges).size, cfg.virtual_max_beams),
            scales=scales,
            iterations=iterations,
            max_normal_angle=cfg.max_normal_angle,
            min_beams=cfg.min_axis_beams,
            scale_range=(cfg.min_scale, cfg.max_scale),
        )

    def fit(self, endpoints_base: np.ndarray, state: np.ndarray) -> float:
        """Share of the endpoints that, scaled at ``state`` ``(x, y, theta, a, b)``, lie within the
        confidence's ``fit_tolerance`` of the drawing."""
        pts = scale_scan(endpoints_base, state[:3], state[3], state[4], self.direction)
        d = self.field.distance_at(pts)
        return float(np.count_nonzero(d <= self.config.confidence.fit_tolerance) / max(len(d), 1))

    def observe(self, scan: LaserScan) -> ScanObservation | None:
        """The scan with its end points [true m] in ``base_link``, or None when it has none."""
        ends = scan.endpoints(self.config.max_beams)
        return ScanObservation(scan, ends) if ends.shape[0] else None

    def weigh(self, particles: np.ndarray, weights: np.ndarray, obs: ScanObservation) -> np.ndarray:
        """``exp(log w + T L - Laplace - max)`` ``(N,)`` (module docstring, eq. 7)."""
        cfg = self.config
        scan, endpoints_base = obs.scan, obs.endpoints
        logw = np.log(weights) + cfg.temperature * self.field_loglik(particles, scan, endpoints_base)
        best = particles[int(np.argmax(logw))]
        if cfg.virtual_min_fit > 0.0 and self.fit(endpoints_base, best) < cfg.virtual_min_fit:
            av, bv = None, None  # raytraced from where the scan does not fit: the scale of somewhere else
        else:
            av, bv = self.virtual_scales(best[:3], scan, scales=(best[3], best[4]), iterations=cfg.virtual_iterations)
        mem = self.memory
        mem.virtual = (av, bv)
        for k, v in enumerate((av, bv)):
            if v is not None:
                mem.log_scale_sum[k] += math.log(v)
                mem.scale_count[k] += 1
        if av is not None:
            logw -= np.abs(av - particles[:, 3]) / cfg.laplace_scale[0]
        if bv is not None:
            logw -= np.abs(bv - particles[:, 4]) / cfg.laplace_scale[1]
        logw -= logw.max()
        return np.exp(logw)


class ScaleMCL(ParticleFilter):
    """Particle filter over ``(x, y, theta, a, b)`` on a sketched map.

    The :class:`~toponav.localization.particle_filter.ParticleFilter` core
    with :class:`ScaleMotion` (eq. 6) and :class:`ScaleMeasurement` (eq. 7),
    which share a :class:`ScaleMemory`, and the posterior-mean estimate.

    Parameters
    ----------
    grid
        The sketch; its occupied cells are the drawn walls.
    config
        Filter parameters.
    rng
        The filter's only source of randomness: the same generator state and
        inputs give bit-identical particles.
    direction
        Angle ``phi`` [rad] of the sketch's ``a`` axis in the map frame (the
        dominant wall direction).

    Notes
    -----
    The filter must be initialised with :meth:`init_pose` (the paper's
    user-given start pose) before :meth:`update`.

    Examples
    --------
    A room drawn 1.5 times too wide: the filter finds the scale along x.

    >>> import numpy as np
    >>> from toponav.core.types import LaserScan
    >>> from toponav.maps.raycast import Raycaster
    >>> room = np.zeros((60, 80), dtype=bool); room[[0, -1], :] = True; room[:, [0, -1]] = True
    >>> world = OccupancyGrid.from_masks(room, 0.05)  # 4 x 3 m
    >>> wide = np.zeros((60, 120), dtype=bool); wide[[0, -1], :] = True; wide[:, [0, -1]] = True
    >>> sketch = OccupancyGrid.from_masks(wide, 0.05)  # drawn 6 x 3 m
    >>> beams = np.linspace(-np.pi, np.pi, 180, endpoint=False)
    >>> scan = LaserScan(Raycaster(world).cast_poses(np.array([2.0, 1.5, 0.0]), beams, 8.0), beams, 0.05, 8.0)
    >>> f = ScaleMCL(sketch, ScaleMCLConfig(particles=300), np.random.default_rng(0), direction=0.0)
    >>> a0, b0 = f.init_pose([3.0, 1.5, 0.0], [0.05, 0.05, 0.02], scan=scan)
    >>> round(a0, 1), round(b0, 1)
    (1.5, 1.0)
    """

    def __init__(self, grid: OccupancyGrid, config: ScaleMCLConfig, rng: np.random.Generator, direction: float) -> None:
        if not isinstance(config, ScaleMCLConfig):
            raise ConfigError(f"config must be a ScaleMCLConfig, got {type(config).__name__}")
        if not np.isfinite(direction):
            raise ConfigError(f"direction must be a finite angle [rad], got {direction!r}")
        self.grid = grid
        self.config = config
        self.direction = float(direction)
        self.memory = ScaleMemory()
        measurement = ScaleMeasurement(grid, config, self.direction, self.memory)
        self.field = measurement.field
        self.raycaster = measurement.raycaster
        super().__init__(
            ScaleMotion(config, self.direction, self.memory), measurement, rng, dim=5, particles=config.particles,
            update_min_d=config.update_min_d, update_min_a=config.update_min_a,
            resample_ess_ratio=config.resample_ess_ratio, confidence=config.confidence,
        )  # fmt: skip
        self._particles[:, 3:] = 1.0

    # -- initialisation ----------------------------------------------------------
    def initial_scales(self, pose, scan: LaserScan) -> tuple[float, float]:
        """``(a0, b0)`` from eq. 8 at ``pose``; 1 for an axis without enough beams."""
        a, b = self.sensor.virtual_scales(np.asarray(pose, dtype=np.float64), scan)
        return (1.0 if a is None else a), (1.0 if b is None else b)

    def init_pose(
        self,
        pose,
        std,
        scan: LaserScan | None = None,
        scales: tuple[float, float] | None = None,
        *,
        scale_std: float | None = None,
        particles: int | None = None,
        free_only: bool = False,
        keep_scale_memory: bool = False,
    ) -> tuple[float, float]:
        """Gaussian initialisation around ``pose`` with scales around ``(a0, b0)``.

        Parameters
        ----------
        pose
            ``(3,)`` ``T_map_base`` on the sketch.
        std
            ``(3,)`` standard deviations [m, m, rad].
        scan
            The scan at ``pose``: the initial scales come from eq. 8 there
            (1 on an axis without enough beams) unless ``scales`` is given.
        scales
            Initial ``(a0, b0)``; default from ``scan``, else ``(1, 1)``.
        scale_std
            Relative spread of the scales (default ``init_scale_std``): a
            re-localization spreads them wider.
        particles
            Number of particles from now on (default: the configured number).
        free_only
            Draw again (up to 20 times) the poses that fall off the sketch's free cells.
        keep_scale_memory
            Keep the drawing's overall scale learnt so far (a re-seed on the same drawing),
            instead of starting it afresh from ``(a0, b0)``.

        Returns
        -------
        tuple
            The ``(a0, b0)`` used (clipped to ``[min_scale, max_scale]``).
        """
        mean = np.asarray(pose, dtype=np.float64).reshape(-1)
        sd = np.asarray(std, dtype=np.float64).reshape(-1)
        if mean.shape != (3,) or sd.shape != (3,):
            raise ConfigError(f"init_pose needs pose (3,) and std (3,), got {mean.shape} and {sd.shape}")
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(sd)) and np.all(sd >= 0.0)):
            raise ConfigError(f"init_pose needs a finite pose and non-negative std, got {mean}, {sd}")
        cfg = self.config
        if scales is not None:
            a0, b0 = (float(v) for v in scales)
            if not (a0 > 0.0 and b0 > 0.0 and np.isfinite(a0) and np.isfinite(b0)):
                raise ConfigError(f"scales must be two positive numbers, got {scales!r}")
        elif scan is not None:
            a0, b0 = self.initial_scales(mean, scan)
        else:
            a0, b0 = 1.0, 1.0
        a0 = min(max(a0, cfg.min_scale), cfg.max_scale)
        b0 = min(max(b0, cfg.min_scale), cfg.max_scale)
        n = cfg.particles if particles is None else int(particles)
        if n < 1:
            raise ConfigError(f"init_pose needs at least one particle, got {particles!r}")
        p = np.empty((n, 5), dtype=np.float64)
        p[:, :3] = gaussian_poses(mean, sd, n, self.rng, self._on_free if free_only else None)
        p[:, 2] = wrap_angle(p[:, 2])
        p[:, 3:] = (a0, b0)
        s_std = cfg.init_scale_std if scale_std is None else float(scale_std)
        if s_std > 0.0:
            p[:, 3:] *= _gamma(self.rng, s_std, n)
        np.clip(p[:, 3:], cfg.min_scale, cfg.max_scale, out=p[:, 3:])
        self.memory.virtual = (None, None)
        if not keep_scale_memory:
            # The sketch's overall scale per axis (scale_reversion): the mean log of the initial
            # scales and of every virtual measurement since.
            self.memory.log_scale_sum = np.log([a0, b0])
            self.memory.scale_count = np.ones(2)
        self._reset(p)
        return a0, b0

    def _on_free(self, xy: np.ndarray) -> np.ndarray:
        """``(N,)`` whether sketch points ``(N, 2)`` lie on free cells of the drawing."""
        g = self.grid.geometry
        rc = g.world_to_cell(xy)
        inside = g.contains(rc)
        out = np.zeros(len(xy), dtype=bool)
        out[inside] = self.grid.free[rc[inside, 0], rc[inside, 1]]
        return out

    # -- filtering ---------------------------------------------------------------
    def _start(self) -> None:
        raise ConfigError("ScaleMCL needs init_pose() before update(): the start pose is user-given")

    def update(self, odom, scan: LaserScan | None) -> bool:
        """Feed one odometry pose and, optionally, a scan.

        The particles move once the odometry has moved ``update_min_d`` or
        ``update_min_a`` since the last filter update; a scan is weighed then,
        and also when it is the first scan since an initialisation or since a
        motion step that had no scan.

        Parameters
        ----------
        odom
            ``(3,)`` cumulative odometry pose ``T_odom_base`` [true m, rad].
        scan
            The scan taken at ``odom``, or None.

        Returns
        -------
        bool
            True when the filter ran a measurement update.
        """
        return super().update(odom, scan)

    def field_loglik(self, particles, scan: LaserScan, endpoints_base: np.ndarray | None = None) -> np.ndarray:
        """``(N,)`` summed (untempered) field log-likelihood of ``(N, 5)`` particles for ``scan``."""
        return self.sensor.field_loglik(particles, scan, endpoints_base)

    def _after_weighing(self, obs: ScanObservation, total: float) -> None:
        self._judge(obs.endpoints)

    def _fit(self, endpoints_base: np.ndarray, state: np.ndarray) -> float:
        """Share of the endpoints that, scaled at ``state`` ``(x, y, theta, a, b)``, lie near the drawing."""
        return self.sensor.fit(endpoints_base, state)

    def _judge(self, endpoints_base: np.ndarray) -> None:
        """Feed the monitor: the fit of the scaled scan at the posterior mean, and its spread."""
        mean, std = self._stats()
        self.monitor.update(self._fit(endpoints_base, mean), float(np.hypot(std[0], std[1])))

    # -- read-out ------------------------------------------------------------------
    def virtual_measurement(self) -> tuple[float | None, float | None]:
        """The last virtual scale measurement ``(a', b')`` (None on an axis without one)."""
        return self.memory.virtual

    def _stats(self) -> tuple[np.ndarray, np.ndarray]:
        """Weighted mean ``(5,)`` and standard deviations ``(5,)`` of the posterior of the last update."""
        p, w = self._post_particles, self._post_weights
        w = w / w.sum()
        mth = math.atan2(float(w @ np.sin(p[:, 2])), float(w @ np.cos(p[:, 2])))
        mean = w @ p
        mean[2] = mth
        dev = p - mean
        dev[:, 2] = wrap_angle(p[:, 2] - mth)
        std = np.sqrt(np.maximum(w @ (dev * dev), 0.0))
        return mean, std

    def estimate(self) -> np.ndarray:
        """``(5,)`` ``(x, y, theta, a, b)`` now.

        The weighted mean of the posterior of the last update (circular mean
        for theta), moved by the odometry since through its own metric.
        """
        if not self._initialized:
            raise ConfigError("ScaleMCL has no estimate before init_pose()")
        mean, _ = self._stats()
        if self._odom_ref is not None and self._odom_last is not None:
            d = self._odom_since_update()
            if np.any(d != 0.0):
                c, s = math.cos(mean[2]), math.sin(mean[2])
                dm = np.array([c * d[0] - s * d[1], s * d[0] + c * d[1]])
                mean[:2] += _metric(mean[3], mean[4], self.direction) @ dm
                mean[2] = float(wrap_angle(mean[2] + d[2]))
        return mean

    def converged(self, pos_std: float = 0.3, ang_std: float = 0.2, scale_std: float = 0.1) -> bool:
        """True when the posterior is tight.

        Parameters
        ----------
        pos_std
            Largest allowed positional standard deviation [sketch m] (per axis).
        ang_std
            Largest allowed heading standard deviation [rad].
        scale_std
            Largest allowed relative standard deviation of each scale.
        """
        if not self._initialized:
            return False
        mean, std = self._stats()
        return bool(
            max(std[0], std[1]) <= pos_std
            and std[2] <= ang_std
            and std[3] <= scale_std * mean[3]
            and std[4] <= scale_std * mean[4]
        )
