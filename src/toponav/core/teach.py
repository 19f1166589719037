"""Teach runs: a drive a person made once, with the place names they typed on the way.

A :class:`TeachRun` is pure data (arrays and strings), so every layer can take
one: the simulator's scripted teacher (:mod:`toponav.sim.teacher`) and the ROS
bag reader (:mod:`toponav.io.teach_bag`) produce them, :mod:`toponav.io.teach_run`
saves and loads them as a folder, :mod:`toponav.topology.build_teach` turns
them into place graphs, and the visual methods (``place-graph``, later
``image-mcl`` and ``qualitative``) navigate on them.

Frames are indexed ``0 .. K-1`` in time order. Every frame has a time [s] and
the cumulative odometry pose ``T_odom_base`` (the teach run's own ``map``
frame); the simulator also keeps the true pose ``T_world_base`` for scoring
(never shown to a navigator). A frame carries an image, or only features
(see :class:`TeachRun` ``features``), or both.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from toponav.core.errors import TeachRunError

PLACE = "place"
"""The event kind of a typed place name."""


@dataclass(frozen=True)
class TeachEvent:
    """Something the teacher did during the run, at frame ``frame`` (time ``t`` [s]).

    ``kind`` is a short tag (:data:`PLACE` for a typed place name) and ``value``
    its text.
    """

    frame: int
    t: float
    kind: str
    value: str


@dataclass(frozen=True)
class TeachSegment:
    """The frames between two consecutive place names: ``first`` .. ``last`` (both included)."""

    source: str
    target: str
    first: int
    last: int

    @property
    def frames(self) -> np.ndarray:
        """``(last - first + 1,)`` frame indices in teach order."""
        return np.arange(self.first, self.last + 1)


@dataclass(frozen=True, eq=False)
class TeachRun:
    """A recorded teach drive.

    Parameters
    ----------
    t
        ``(K,)`` frame times [s], strictly increasing.
    odom
        ``(K, 3)`` odometry poses ``T_odom_base`` [m, m, rad] at the frames.
    images
        K ``(H, W, 3)`` uint8 RGB frames (all the same shape), or None for a
        run that keeps features only.
    truth
        ``(K, 3)`` true poses ``T_world_base`` for evaluation, or None (a real
        robot's drive).
    events
        What the teacher did, in time order (place names).
    camera
        The camera that took the frames (a :class:`~toponav.core.types.CameraSpec`),
        or None when unknown.
    features
        K per-frame feature sets (:class:`toponav.vision.features.Features`) or
        None; kept opaque here so that this layer stays pure data.
    meta
        JSON-compatible facts about the run (world, lighting, route, seed).
    """

    t: np.ndarray
    odom: np.ndarray
    images: list[np.ndarray] | None = None
    truth: np.ndarray | None = None
    events: tuple[TeachEvent, ...] = ()
    camera: Any = None
    features: list[Any] | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=np.float64).reshape(-1)
        k = t.size
        if k == 0:
            raise TeachRunError("a teach run needs at least one frame")
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise TeachRunError("teach run frame times must be finite and strictly increasing")
        odom = np.asarray(self.odom, dtype=np.float64)
        if odom.shape != (k, 3) or not np.all(np.isfinite(odom)):
            raise TeachRunError(f"teach run odometry must be ({k}, 3) finite poses, got shape {odom.shape}")
        truth = None
        if self.truth is not None:
            truth = np.asarray(self.truth, dtype=np.float64)
            if truth.shape != (k, 3):
                raise TeachRunError(f"teach run true poses must be ({k}, 3), got shape {truth.shape}")
        if self.images is None and self.features is None:
            raise TeachRunError("a teach run needs images or features for its frames")
        if self.images is not None:
            if len(self.images) != k:
                raise TeachRunError(f"teach run has {k} frames but {len(self.images)} images")
            shape = np.shape(self.images[0])
            if len(shape) != 3 or shape[2] != 3:
                raise TeachRunError(f"teach run images must be (H, W, 3), got {shape}")
            for i, im in enumerate(self.images):
                if np.shape(im) != shape or np.asarray(im).dtype != np.uint8:
                    raise TeachRunError(
                        f"teach run image {i}: expected uint8 {shape}, got {np.asarray(im).dtype} {np.shape(im)}"
                    )
        if self.features is not None and len(self.features) != k:
            raise TeachRunError(f"teach run has {k} frames but {len(self.features)} feature sets")
        for e in self.events:
            if not 0 <= e.frame < k:
                raise TeachRunError(f"teach event {e.kind} {e.value!r}: frame {e.frame} is not in 0..{k - 1}")
            if not e.value:
                raise TeachRunError(f"teach event {e.kind} at frame {e.frame}: empty value")
        frames = [e.frame for e in self.events]
        if frames != sorted(frames):
            raise TeachRunError("teach events must be in frame order")
        for arr in (t, odom) + ((truth,) if truth is not None else ()):
            arr.setflags(write=False)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "odom", odom)
        object.__setattr__(self, "truth", truth)
        object.__setattr__(self, "events", tuple(self.events))
        object.__setattr__(self, "meta", dict(self.meta))

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def image_shape(self) -> tuple[int, int, int] | None:
        """``(H, W, 3)`` of the frames, or None without images."""
        return None if self.images is None else tuple(np.shape(self.images[0]))  # type: ignore[return-value]

    def places(self) -> list[TeachEvent]:
        """The place-name events, in order (a name typed again on a revisit appears again)."""
        return [e for e in self.events if e.kind == PLACE]

    def place_names(self) -> list[str]:
        """Distinct place names, in the order they were first typed."""
        return list(dict.fromkeys(e.value for e in self.places()))

    def segments(self) -> list[TeachSegment]:
        """The stretches between consecutive place names (one per traversal, repeats included)."""
        ev = self.places()
        return [
            TeachSegment(a.value, b.value, a.frame, b.frame)
            for a, b in zip(ev[:-1], ev[1:])
            if b.frame > a.frame and a.value != b.value
        ]

    def with_features(self, features: list[Any]) -> TeachRun:
        """A copy that carries ``features`` (one set per frame)."""
        return replace(self, features=list(features))

    def odometry_travel(self) -> np.ndarray:
        """``(K,)`` cumulative odometry distance [m] from the first frame."""
        d = np.hypot(*np.diff(self.odom[:, :2], axis=0).T)
        return np.r_[0.0, np.cumsum(d)]

    def frame_at(self, t: float) -> int:
        """The last frame taken at or before time ``t`` [s] (0 before the first)."""
        return max(int(np.searchsorted(self.t, t, side="right")) - 1, 0)


__all__ = ["PLACE", "TeachEvent", "TeachRun", "TeachSegment"]
