"""Visual topological maps from a teach run: a node every 2 m of odometry, look-alike neighbours merged.

The image-MCL paper's mapping stage: while a person drives the robot, a node
is made every ``spacing`` (2 m) of odometry and joined to the previous one;
a node whose view looks like the previous kept node's is merged into it, as
long as the kept nodes stay at most ``merge_within`` (6 m) apart. "Looks
like" is the coarse-to-fine similarity of the two nodes' key frames above
``merge_similarity`` (0.8, the paper's threshold for "the same place").
The node policy is :class:`toponav.topology.build_teach.EveryDistance` with
that merge test; the graph is :func:`~toponav.topology.build_teach.build_teach_graph`'s.

Each node holds its images: the teach frames every ``image_every`` (0.5 m)
of odometry that lie closer (in travel) to it than to any other node. The
images go into one :class:`~toponav.vision.coarse_to_fine.ImageDatabase`
(VLAD + verified SIFT matches), each with its teach pose (``map`` frame: the
teach run's odometry), so image MCL weighs particles by where the retrieved
images were taken.

On disk a map is two files: ``MAP.json`` (the :class:`~toponav.topology.graph.TopoMap`;
its ``attrs["images"]`` lists every image's pose, node, teach frame and, for
simulated runs, true pose for scoring) and ``MAP.images.npz`` beside it (the
database: encoder, global vectors, local features).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from toponav.core.errors import ConfigError, MapFormatError
from toponav.core.teach import TeachRun
from toponav.topology.build_teach import EveryDistance, build_teach_graph
from toponav.topology.graph import TopoMap
from toponav.vision.camera_model import camera_model
from toponav.vision.coarse_to_fine import CoarseToFineConfig, ImageDatabase, similarity_of, verified_matches
from toponav.vision.features import FeatureConfig, FeatureExtractor, Features


@dataclass(frozen=True)
class VisualMapConfig:
    """How a visual topological map is built (defaults: the image-MCL paper's).

    Parameters
    ----------
    spacing
        A node every this much odometry travel [m].
    merge_within
        Kept neighbouring nodes are at most this far apart [m].
    merge_similarity
        A node whose key frame is more similar than this to the previous kept node's is merged into it.
    image_every
        A database image every this much odometry travel [m].
    n_features
        SIFT keypoints per image.
    vlad_words, vlad_pca
        VLAD vocabulary size and whitened dimension of the coarse stage.
    retrieval
        The coarse-to-fine stages.
    """

    spacing: float = 2.0
    merge_within: float = 6.0
    merge_similarity: float = 0.8
    image_every: float = 0.5
    n_features: int = 500
    vlad_words: int = 64
    vlad_pca: int = 256
    retrieval: CoarseToFineConfig = field(default_factory=CoarseToFineConfig)

    def __post_init__(self) -> None:
        for name in ("spacing", "image_every"):
            v = getattr(self, name)
            if not (v > 0 and np.isfinite(v)):
                raise ConfigError(f"{name} must be positive [m], got {v!r}")
        if not self.merge_within >= 0:
            raise ConfigError(f"merge_within must be >= 0 [m], got {self.merge_within!r}")
        if not 0.0 < self.merge_similarity <= 1.0:
            raise ConfigError(f"merge_similarity must be in (0, 1], got {self.merge_similarity!r}")
        if int(self.n_features) < 10 or int(self.vlad_words) < 2 or int(self.vlad_pca) < 0:
            raise ConfigError("n_features must be >= 10, vlad_words >= 2, vlad_pca >= 0")


def feature_config(config: VisualMapConfig) -> FeatureConfig:
    """The local features a map's images (and its queries) use."""
    return FeatureConfig(kind="sift", n_features=int(config.n_features))


@dataclass(frozen=True, eq=False)
class VisualMap:
    """A visual topological map: the graph, its image database and where each image was taken.

    Attributes
    ----------
    topomap
        Nodes (``attrs``: ``frame``, ``images``) and edges (the teach frames between nodes).
    database
        The images' encoder, global vectors and local features.
    poses
        ``(M, 3)`` image poses [m, m, rad] in the ``map`` frame (the teach odometry).
    node_index
        ``(M,)`` index into :attr:`node_ids` of each image's node.
    frames
        ``(M,)`` teach frame of each image.
    truth
        ``(M, 3)`` true poses (``world`` frame) of the images, or None; for scoring only.
    camera
        The camera the images were taken with, or None.
    """

    topomap: TopoMap
    database: ImageDatabase
    poses: np.ndarray
    node_index: np.ndarray
    frames: np.ndarray
    truth: np.ndarray | None = None
    camera: Any = None

    @property
    def node_ids(self) -> list[str]:
        return self.topomap.node_ids

    def node_images(self, node_id: str) -> np.ndarray:
        """Image ids held by a node."""
        return np.flatnonzero(self.node_index == self.node_ids.index(node_id))

    def place_nodes(self, name: str) -> list[str]:
        """Node ids of every visit of a place name (``name``, ``name@2``, ...); empty when never named."""
        return [n.id for n in self.topomap.nodes if n.name and base_name(n.name) == name]

    def key_image(self, node_id: str) -> int:
        """The image taken nearest the node's own frame."""
        frame = int(self.topomap.node(node_id).attrs["frame"])
        ids = self.node_images(node_id)
        return int(ids[np.argmin(np.abs(self.frames[ids] - frame))])

    def to_world(self, xy_map: np.ndarray) -> np.ndarray:
        """Map-frame positions ``(K, 2)`` -> world frame through the nearest image's odometry-to-truth offset."""
        if self.truth is None:
            raise ConfigError("the map keeps no true poses (a real robot's teach run)")
        p = np.atleast_2d(np.asarray(xy_map, dtype=np.float64))[:, :2]
        j = np.argmin(((p[:, None, :] - self.poses[None, :, :2]) ** 2).sum(-1), axis=1)
        a, b = self.poses[j], self.truth[j]
        d = p - a[:, :2]
        th = b[:, 2] - a[:, 2]
        c, s = np.cos(th), np.sin(th)
        return b[:, :2] + np.column_stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]])

    # -- files ----------------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write ``path`` (the TopoMap JSON) and ``<stem>.images.npz`` beside it; returns the npz path."""
        path = Path(path)
        npz = database_path(path)
        tm = self.topomap.copy()
        tm.attrs["images"] = {
            "file": npz.name,
            "poses": self.poses.tolist(),  # full precision: a loaded map weighs exactly as the built one
            "node": self.node_index.astype(int).tolist(),
            "frame": self.frames.astype(int).tolist(),
            "truth": None if self.truth is None else self.truth.tolist(),
        }
        if self.camera is not None:
            import json
            from dataclasses import asdict

            tm.attrs["camera"] = json.loads(json.dumps(asdict(self.camera)))
        self.database.save(npz)
        tm.save(path)
        return npz

    @classmethod
    def load(cls, path: str | Path) -> VisualMap:
        """Read a map written by :meth:`save`."""
        path = Path(path)
        tm = TopoMap.load(path)
        info = tm.attrs.get("images")
        if not isinstance(info, dict) or "poses" not in info:
            raise MapFormatError(f"{path}: not a visual map (no attrs.images); build one with `toponav build visual`")
        npz = path.parent / str(info.get("file", database_path(path).name))
        if not npz.is_file():
            raise MapFormatError(f"{path}: its image database {npz} is missing")
        db = ImageDatabase.load(npz)
        try:
            poses = np.asarray(info["poses"], dtype=np.float64).reshape(-1, 3)
            node = np.asarray(info["node"], dtype=np.int64)
            frames = np.asarray(info["frame"], dtype=np.int64)
            truth = None if info.get("truth") is None else np.asarray(info["truth"], dtype=np.float64).reshape(-1, 3)
        except (TypeError, ValueError, KeyError) as err:
            raise MapFormatError(f"{path}: attrs.images: {err}") from None
        m = len(poses)
        if len(db) != m or node.shape != (m,) or frames.shape != (m,) or (truth is not None and len(truth) != m):
            raise MapFormatError(f"{path}: attrs.images lists {m} images, the database {npz.name} holds {len(db)}")
        if m and (node.min() < 0 or node.max() >= len(tm)):
            raise MapFormatError(f"{path}: attrs.images.node: indices must be in 0..{len(tm) - 1}")
        cam = None
        if isinstance(tm.attrs.get("camera"), dict):
            from toponav.core.types import CameraSpec, LightingSpec

            try:
                d = {k: tuple(v) if isinstance(v, list) else v for k, v in tm.attrs["camera"].items()}
                lt = {k: tuple(v) if isinstance(v, list) else v for k, v in dict(d.pop("lighting")).items()}
                cam = CameraSpec(**d, lighting=LightingSpec(**lt))
            except (TypeError, ValueError, KeyError, ConfigError) as err:
                raise MapFormatError(f"{path}: attrs.camera: {err}") from None
        return cls(tm, db, poses, node, frames, truth, cam)


def database_path(map_path: str | Path) -> Path:
    """``MAP.images.npz`` beside ``MAP.json``."""
    p = Path(map_path)
    return p.with_name(p.stem + ".images.npz")


def run_features(run: TeachRun, config: FeatureConfig, frames: np.ndarray | None = None) -> list[Features]:
    """SIFT features of ``run``'s frames (its own when it carries features of this kind)."""
    idx = np.arange(len(run)) if frames is None else np.asarray(frames)
    if run.features is not None and run.features and run.features[0].kind == config.kind:
        return [run.features[int(i)] for i in idx]
    if run.images is None:
        raise ConfigError("the teach run has neither SIFT features nor images to extract them from")
    fx = FeatureExtractor(config, camera_model(run.camera) if run.camera is not None else None)
    return [fx(run.images[int(i)]) for i in idx]


def image_frames(run: TeachRun, every: float) -> np.ndarray:
    """Teach frames every ``every`` [m] of odometry travel (first and last included)."""
    s = run.odometry_travel()
    marks = np.arange(0.0, s[-1] + 1e-9, every)
    f = np.unique(np.searchsorted(s, marks).clip(0, len(run) - 1))
    return np.unique(np.r_[f, len(run) - 1])


VISIT = "@"
"""A place name typed again later in the run names a node of its own: ``name@2``, ``name@3``, ..."""


def distinct_visits(run: TeachRun) -> TeachRun:
    """``run`` with each repeated place name renamed ``name@k`` (its k-th visit).

    The graph builder makes one node of a name; a visual map keeps one node per
    visit instead, because the odometry of a revisit has drifted from the first
    visit's (a node's images, taken facing another way, are another place to a
    front camera, and the map frame of the path is the odometry's).
    """
    seen: dict[str, int] = {}
    events = []
    for e in run.events:
        if e.kind != "place":
            events.append(e)
            continue
        k = seen.get(e.value, 0) + 1
        seen[e.value] = k
        events.append(replace(e, value=e.value if k == 1 else f"{e.value}{VISIT}{k}"))
    return replace(run, events=tuple(events))


def base_name(name: str) -> str:
    """A node's place name without its visit suffix."""
    return name.split(VISIT, 1)[0]


def build_visual_map(
    run: TeachRun, rng: np.random.Generator, config: VisualMapConfig | None = None, progress=None
) -> VisualMap:
    """The visual topological map of one teach run.

    Parameters
    ----------
    run
        The teach drive (images with a camera, or SIFT features).
    rng
        Seeds the vocabulary and the verification's RANSAC.
    config
        Node spacing, merging, images, retrieval.
    progress
        Optional ``callable(done, total)`` for the feature extraction.

    Raises
    ------
    ConfigError
        A run that is too short for two nodes, or without images or features.
    """
    c = config or VisualMapConfig()
    run = distinct_visits(run)
    frames = image_frames(run, c.image_every)
    fc = feature_config(c)
    feats: dict[int, Features] = {}
    fx = None
    if not (run.features is not None and run.features and run.features[0].kind == fc.kind):
        if run.images is None:
            raise ConfigError("the teach run has neither SIFT features nor images to extract them from")
        fx = FeatureExtractor(fc, camera_model(run.camera) if run.camera is not None else None)

    def feature(i: int) -> Features:
        i = int(i)
        if i not in feats:
            feats[i] = fx(run.images[i]) if fx is not None else run.features[i]  # type: ignore[index]
        return feats[i]

    for k, f in enumerate(frames):
        feature(f)
        if progress is not None:
            progress(k + 1, len(frames))
    db = ImageDatabase.train([feats[int(f)] for f in frames], rng, words=c.vlad_words, pca=c.vlad_pca,
                             config=c.retrieval)  # fmt: skip
    merge_rng = np.random.default_rng(rng.integers(2**63))

    def looks_alike(_run: TeachRun, a: int, b: int) -> bool:
        n = verified_matches(feature(a), feature(b), merge_rng, c.retrieval)
        return similarity_of(n, c.retrieval.half_inliers) > c.merge_similarity

    graph = build_teach_graph([run], EveryDistance(c.spacing, c.merge_within, looks_alike))
    tm = graph.topomap
    ids = tm.node_ids
    s = run.odometry_travel()
    node_s = np.array([s[int(tm.node(n).attrs["frame"])] for n in ids])
    node_index = np.argmin(np.abs(s[frames][:, None] - node_s[None, :]), axis=1)
    for k, n in enumerate(ids):
        tm.node(n).attrs["images"] = np.flatnonzero(node_index == k).astype(int).tolist()
    tm.attrs.update(
        source="teach",
        policy="every_distance",
        spacing=c.spacing,
        merge_within=c.merge_within,
        merge_similarity=c.merge_similarity,
        image_every=c.image_every,
        nodes_before_merge=int(len(EveryDistance(c.spacing, c.merge_within).choose(run))),
    )
    truth = None if run.truth is None else run.truth[frames].copy()
    return VisualMap(tm, db, run.odom[frames].copy(), node_index.astype(np.int64), frames.astype(np.int64), truth,
                     run.camera)  # fmt: skip


__all__ = [
    "VISIT",
    "VisualMap",
    "VisualMapConfig",
    "base_name",
    "build_visual_map",
    "database_path",
    "distinct_visits",
    "feature_config",
    "image_frames",
    "run_features",
]
