"""Qualitative localization with vision and odometry: the topo-metric map and the localizer of the
``qualitative`` method (Bazeille, Battesti and Filliat).

**Mapping** (:func:`build_qualitative_map`): a node every 0.5 m or 10 deg of
odometry (:class:`~toponav.topology.build_teach.EveryStep`), each with its
image's ORB features and visual words (a static vocabulary trained once on
the run's node images). Node by node, the Bayesian loop-closure filter
(:class:`~toponav.vision.loop_closure.LoopClosureDetector`, mapping mode:
a closure is accepted only when the robot is back very close to the place:
heading change under ``max_heading``) looks for the place the image shows;
every accepted closure adds a constraint "same place, heading changed by
the image shift" and the graph is relaxed
(:func:`~toponav.localization.relaxation.relax`) so that node poses agree
with the odometry and the closures.

**Localization** (:class:`QualitativeLocalizer`, navigation mode: the map
is fixed and the heading threshold is off): an image is processed whenever
the odometry has moved ``process_distance`` or turned ``process_angle``
since the last one. On an accepted closure with node ``k`` the position is
node ``k``'s pose turned by the heading change the image shows (the paper
assumes the image motion is a rotation only); between closures it is that
pose composed with the odometry since (when two verified places bracket the
robot, one image larger and one smaller than the live one, the position is
interpolated between them where the log scale crosses 0: a refinement of
the paper's snap to the node). The filter's belief (which node,
with the odometry offset since) is the qualitative position.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from toponav.core.errors import ConfigError
from toponav.core.pose_graph import PoseGraph
from toponav.core.se2 import compose, relative, wrap_angle
from toponav.core.teach import TeachRun
from toponav.localization.relaxation import RelaxConfig, relax
from toponav.topology.build_teach import EveryStep
from toponav.topology.graph import TopoMap
from toponav.vision.camera_model import camera_model
from toponav.vision.features import FeatureConfig, FeatureExtractor, Features
from toponav.vision.loop_closure import Closure, LoopClosureConfig, LoopClosureDetector
from toponav.vision.vocabulary import Vocabulary


@dataclass(frozen=True)
class QualitativeMapConfig:
    """How the topo-metric map is built (the paper's defaults).

    Parameters
    ----------
    node_distance, node_angle
        A node every this far [m] or this much turn [rad] of odometry.
    n_features, orb_patch
        ORB keypoints per image and the ORB patch [px].
    vocabulary_size
        Visual words of the static vocabulary.
    vocabulary_seed
        Seeds the vocabulary's k-means and the RANSAC draws.
    closure
        The loop-closure filter in mapping mode.
    max_heading
        Mapping mode's closure threshold on the heading change [rad].
    closure_sigma_xy, closure_sigma_theta
        Standard deviations [m], [rad] of a closure constraint.
    odom_sigma_xy, odom_sigma_theta
        Odometry constraint standard deviations per metre travelled (plus a floor of a tenth of that).
    """

    node_distance: float = 0.5
    node_angle: float = math.radians(10.0)
    n_features: int = 300
    orb_patch: int = 15
    vocabulary_size: int = 500
    vocabulary_seed: int = 0
    closure: LoopClosureConfig = field(default_factory=LoopClosureConfig)
    max_heading: float = math.radians(15.0)
    closure_sigma_xy: float = 0.25
    closure_sigma_theta: float = math.radians(3.0)
    odom_sigma_xy: float = 0.05
    odom_sigma_theta: float = math.radians(2.0)

    def __post_init__(self) -> None:
        for name in (
            "node_distance",
            "node_angle",
            "max_heading",
            "closure_sigma_xy",
            "closure_sigma_theta",
            "odom_sigma_xy",
            "odom_sigma_theta",
        ):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise ConfigError(f"qualitative map {name} must be positive, got {v!r}")
        if int(self.n_features) < 10 or int(self.vocabulary_size) < 2:
            raise ConfigError("qualitative map needs n_features >= 10 and vocabulary_size >= 2")

    def features(self) -> FeatureConfig:
        return FeatureConfig(kind="orb", n_features=int(self.n_features), orb_patch=int(self.orb_patch))


@dataclass(frozen=True)
class MapClosure:
    """A closure found while mapping: node ``node`` is place ``match`` again, heading changed by ``dtheta``."""

    node: int
    match: int
    dtheta: float
    inliers: int


@dataclass(eq=False)
class QualitativeMap:
    """The topo-metric map: nodes (relaxed poses, their run and frame, names), the closures, the detector
    holding every node's words and features, and the directed graph for route search.

    ``names`` maps a place to the node where its name was first typed; ``place_nodes`` to every node
    where it was typed (a place passed again has a node per visit, each facing its own way).

    ``ms_per_image`` is the mapping CPU time (of the thread) per node image: features, words, the
    filter, RANSAC (not the relaxation). ``topomap`` has a node ``n<k>`` per map node (``attrs``:
    ``run``, ``frame``, ``index``) and one-way edges in the taught direction between consecutive
    nodes, plus two-way closure edges (``kind: closure``).
    """

    poses: np.ndarray
    odom_poses: np.ndarray
    runs: tuple[TeachRun, ...]
    node_run: np.ndarray
    node_frame: np.ndarray
    names: dict[str, int]
    place_nodes: dict[str, list[int]]
    closures: list[MapClosure]
    detector: LoopClosureDetector
    topomap: TopoMap
    ms_per_image: float
    feature_config: FeatureConfig

    def __len__(self) -> int:
        return int(self.poses.shape[0])

    def node_id(self, k: int) -> str:
        return f"n{int(k)}"


def _odom_information(delta: np.ndarray, cfg: QualitativeMapConfig) -> np.ndarray:
    d = float(np.hypot(delta[0], delta[1]))
    sxy = cfg.odom_sigma_xy * max(d, 0.1)
    sth = cfg.odom_sigma_theta * max(d, 0.1) + 0.05 * abs(float(delta[2]))
    return np.diag([1.0 / sxy**2, 1.0 / sxy**2, 1.0 / sth**2])


_VOCAB_CACHE: dict[tuple, Vocabulary] = {}


def node_features(run: TeachRun, frames: np.ndarray, extractor: FeatureExtractor) -> list[Features]:
    """ORB features of ``frames`` of ``run`` (its own when it keeps ORB features, else extracted)."""
    if run.features is not None and run.features and run.features[0].kind == "orb":
        return [run.features[int(f)] for f in frames]
    if run.images is None:
        raise ConfigError("teach run keeps neither images nor ORB features; the qualitative map needs one")
    return [extractor(run.images[int(f)]) for f in frames]


def build_qualitative_map(
    runs: list[TeachRun] | tuple[TeachRun, ...],
    config: QualitativeMapConfig | None = None,
    *,
    relax_config: RelaxConfig | None = None,
    vocabulary: Vocabulary | None = None,
) -> QualitativeMap:
    """Build the topo-metric map of teach ``runs`` incrementally (see the module docstring).

    Raises
    ------
    ConfigError
        No runs, a run without a camera model or images.
    """
    cfg = config or QualitativeMapConfig()
    if not runs:
        raise ConfigError("the qualitative map needs at least one teach run")
    cam = runs[0].camera
    if cam is None:
        raise ConfigError("teach run has no camera model; the qualitative map needs one")
    geo = camera_model(cam)
    fcfg = cfg.features()
    extractor = FeatureExtractor(fcfg, geo)
    policy = EveryStep(cfg.node_distance, cfg.node_angle)
    per_run = []
    t_features = 0.0
    for run in runs:
        choices = policy.choose(run)
        frames = np.array([c.frame for c in choices], dtype=np.int64)
        t0 = time.thread_time()
        per_run.append((run, choices, frames, node_features(run, frames, extractor)))
        t_features += time.thread_time() - t0
    if vocabulary is None:
        key = (tuple(id(r) for r in runs), fcfg, int(cfg.vocabulary_size), int(cfg.vocabulary_seed))
        vocabulary = _VOCAB_CACHE.get(key)
        if vocabulary is None:
            desc = np.concatenate([f.descriptors for _, _, _, fs in per_run for f in fs if len(f)])
            k = min(int(cfg.vocabulary_size), desc.shape[0])
            vocabulary = Vocabulary.train(desc, k, np.random.default_rng(cfg.vocabulary_seed), binary=True)
            if len(_VOCAB_CACHE) > 4:
                _VOCAB_CACHE.clear()
            _VOCAB_CACHE[key] = vocabulary
    from dataclasses import replace

    lc = replace(cfg.closure, max_heading=cfg.max_heading)
    det = LoopClosureDetector(
        vocabulary, lc, np.random.default_rng(cfg.vocabulary_seed + 1), wrap_width=cam.width if geo.wraps else None
    )
    poses: list[np.ndarray] = []
    odom_poses: list[np.ndarray] = []
    node_run: list[int] = []
    node_frame: list[int] = []
    names: dict[str, int] = {}
    place_nodes: dict[str, list[int]] = {}
    ei: list[int] = []
    ej: list[int] = []
    ez: list[np.ndarray] = []
    einfo: list[np.ndarray] = []
    closures: list[MapClosure] = []
    t_images = t_features
    n_images = 0
    for r, (run, choices, frames, feats) in enumerate(per_run):
        det.reset_belief(None)
        for c, f, ft in zip(choices, frames, feats):
            odom = run.odom[int(f)]
            k = len(poses)
            if node_run and node_run[-1] == r:
                prev = k - 1
                delta = relative(odom_poses[prev], odom)
                pose = compose(poses[prev], delta)
                ei.append(prev)
                ej.append(k)
                ez.append(delta)
                einfo.append(_odom_information(delta, cfg))
            else:
                pose = odom.copy()
                if k > 0:  # another run: a weak tie to the first node (the gauge), closures do the rest
                    ei.append(0)
                    ej.append(k)
                    ez.append(relative(poses[0], pose))
                    einfo.append(np.diag([1e-6, 1e-6, 1e-6]))
            t0 = time.thread_time()
            words = vocabulary.assign(ft.descriptors)
            dec = det.observe(odom, ft, words)
            t_images += time.thread_time() - t0
            n_images += 1
            det.add_place(pose, ft, words)
            poses.append(pose)
            odom_poses.append(odom.copy())
            node_run.append(r)
            node_frame.append(int(f))
            if c.name is not None:
                names.setdefault(c.name, k)
                place_nodes.setdefault(c.name, []).append(k)
            cl: Closure | None = dec.closure
            if cl is not None:
                closures.append(MapClosure(k, cl.node, cl.dtheta, cl.inliers))
                ei.append(cl.node)
                ej.append(k)
                ez.append(np.array([0.0, 0.0, cl.dtheta]))
                einfo.append(
                    np.diag([1 / cfg.closure_sigma_xy**2, 1 / cfg.closure_sigma_xy**2, 1 / cfg.closure_sigma_theta**2])
                )
                graph = PoseGraph(np.array(poses), ei, ej, np.array(ez), np.array(einfo))
                res = relax(graph, relax_config or RelaxConfig(initial="given"))
                poses = [p.copy() for p in res.poses]
                det.set_poses(res.poses)
    pa = np.array(poses)
    tm = TopoMap(directed=True, frame="map", attrs={"source": "teach", "policy": "EveryStep", "method": "qualitative"})
    inv = {v: k for k, v in names.items()}
    for k, p in enumerate(pa):
        tm.add_node(f"n{k}", p, name=inv.get(k), kind="place" if k in inv else "node", run=node_run[k],
                    frame=node_frame[k], index=k)  # fmt: skip
    for a, b in zip(ei, ej):
        if node_run[a] == node_run[b] and b == a + 1:
            tm.add_edge(f"n{a}", f"n{b}", length=float(np.hypot(*(pa[b, :2] - pa[a, :2]))), kind="odometry")
    for c in closures:
        d = float(np.hypot(*(pa[c.node, :2] - pa[c.match, :2])))
        for a, b in ((c.node, c.match), (c.match, c.node)):
            if not tm.has_edge(f"n{a}", f"n{b}"):
                tm.add_edge(f"n{a}", f"n{b}", length=d, kind="closure")
    return QualitativeMap(
        pa,
        np.array(odom_poses),
        tuple(runs),
        np.array(node_run),
        np.array(node_frame),
        names,
        place_nodes,
        closures,
        det,
        tm,
        1e3 * t_images / max(n_images, 1),
        fcfg,
    )


@dataclass(frozen=True)
class LocalizerConfig:
    """Navigation mode: process an image every ``process_distance`` [m] or ``process_angle`` [rad] of odometry;
    the filter's parameters (``closure``); ``vision`` False runs on odometry alone."""

    process_distance: float = 0.5
    process_angle: float = math.radians(10.0)
    closure: LoopClosureConfig = field(default_factory=lambda: LoopClosureConfig(exclude_recent=0))
    vision: bool = True

    def __post_init__(self) -> None:
        if not self.process_distance > 0 or not self.process_angle > 0:
            raise ConfigError("process_distance and process_angle must be positive")


class QualitativeLocalizer:
    """The position the qualitative method believes: the last closure's node, turned by the image shift,
    plus the odometry since (see the module docstring)."""

    def __init__(self, qmap: QualitativeMap, config: LocalizerConfig | None = None, rng=None) -> None:
        self.map = qmap
        self.config = config or LocalizerConfig()
        d = qmap.detector
        self.detector = LoopClosureDetector(d.vocabulary, self.config.closure, rng, wrap_width=d.wrap_width)
        self.detector.db = d.db
        self.detector._features = d._features
        self.detector._poses = list(qmap.poses)
        self.detector._pose_arr = qmap.poses.copy()
        self.detector._added_at = [-(10**9)] * len(qmap)
        self.detector._belief = np.zeros(len(qmap))
        cam = qmap.runs[0].camera
        self.extractor = FeatureExtractor(qmap.feature_config, camera_model(cam))
        self.anchor_pose: np.ndarray | None = None
        self.anchor_odom: np.ndarray | None = None
        self.last_processed: np.ndarray | None = None
        self.images = 0
        self.closures = 0
        self.last_closure: Closure | None = None
        self.last_closure_pose: np.ndarray | None = None

    def start(self, pose: np.ndarray, odom: np.ndarray) -> None:
        """Start at ``pose`` (map frame) with the odometry reading ``odom``."""
        self.anchor_pose = np.asarray(pose, dtype=np.float64).copy()
        self.anchor_odom = np.asarray(odom, dtype=np.float64).copy()
        self.last_processed = None
        self.detector.reset_belief(self.anchor_pose, std=0.5)

    def estimate(self, odom: np.ndarray) -> np.ndarray:
        """``(3,)`` pose in the map frame at the odometry reading ``odom``."""
        if self.anchor_pose is None or self.anchor_odom is None:
            raise ConfigError("the localizer has not been started")
        return compose(self.anchor_pose, relative(self.anchor_odom, odom))

    def due(self, odom: np.ndarray) -> bool:
        """Whether an image taken at ``odom`` is to be processed."""
        if not self.config.vision:
            return False
        if self.last_processed is None:
            return True
        d = relative(self.last_processed, odom)
        return bool(np.hypot(d[0], d[1]) >= self.config.process_distance or abs(d[2]) >= self.config.process_angle)

    def observe(self, odom: np.ndarray, image: np.ndarray) -> Closure | None:
        """Process one image (taken at odometry ``odom``); returns the closure when one is accepted."""
        odom = np.asarray(odom, dtype=np.float64)
        self.last_processed = odom.copy()
        self.images += 1
        feats = self.extractor(image)
        dec = self.detector.observe(odom, feats)
        cl = dec.closure
        if cl is None:
            return None
        node = self.map.poses[cl.node]
        xy = node[:2]
        if cl.toward >= 0:  # between two verified places: where the image scale crosses 1
            xy = xy + cl.fraction * (self.map.poses[cl.toward, :2] - xy)
        pose = np.array([xy[0], xy[1], wrap_angle(node[2] + cl.dtheta)])
        self.anchor_pose, self.anchor_odom = pose, odom.copy()
        self.closures += 1
        self.last_closure = cl
        self.last_closure_pose = pose
        return cl


__all__ = [
    "LocalizerConfig",
    "MapClosure",
    "QualitativeLocalizer",
    "QualitativeMap",
    "QualitativeMapConfig",
    "build_qualitative_map",
    "node_features",
]
