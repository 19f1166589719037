"""Teach runs on disk: a folder of PNG frames, an index file and optional features.

Layout of a teach-run folder::

    teach.json        index: {"format": "toponav.teach", "version": 1, "camera": {...} | null,
                               "meta": {...}, "frames": [{"t", "odom": [x, y, th],
                               "truth": [x, y, th] | null, "image": "frames/000000.png" | null}],
                               "events": [{"frame", "t", "kind", "value"}]}
    frames/NNNNNN.png RGB frames (8-bit)
    features.npz      optional: every frame's features, concatenated (see :func:`save_teach_run`)

The folder is written beside its destination under a temporary name and
renamed into place, so a reader never sees half a run and an interrupted
write leaves the old one. Whatever is wrong with a folder (no index, bad JSON,
another format or version, a missing or unreadable frame, arrays of the wrong
shape) raises one :class:`~toponav.core.errors.TeachRunError` naming the file
and what was expected.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from dataclasses import asdict
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from toponav.core.errors import ConfigError, TeachRunError
from toponav.core.teach import TeachEvent, TeachRun
from toponav.core.types import CameraSpec, LightingSpec
from toponav.vision.features import Features

FORMAT = "toponav.teach"
VERSION = 1
INDEX = "teach.json"
FEATURES = "features.npz"
_FEATURE_ARRAYS = ("xy", "size", "angle", "response", "octave", "descriptors", "bearing", "elevation", "angular_size")


def is_teach_run(path: str | Path) -> bool:
    """True for a folder holding a teach-run index."""
    return (Path(path) / INDEX).is_file()


def camera_to_json(spec: CameraSpec | None) -> dict | None:
    return None if spec is None else asdict(spec)


def camera_from_json(d: Any, where: str) -> CameraSpec | None:
    if d is None:
        return None
    if not isinstance(d, dict):
        raise TeachRunError(f"{where}: camera: expected a mapping or null")
    try:
        d = dict(d)
        lighting = LightingSpec(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.pop("lighting", {}).items()})
        d["T_base_camera"] = tuple(d.get("T_base_camera", (0.0, 0.0, 0.0)))
        return CameraSpec(**d, lighting=lighting)
    except (TypeError, ConfigError) as err:
        raise TeachRunError(f"{where}: camera: {err}") from None


def _floats(v: Any, n: int, where: str) -> list[float]:
    if not isinstance(v, list) or len(v) != n or not all(isinstance(x, (int, float)) for x in v):
        raise TeachRunError(f"{where}: expected {n} numbers, got {v!r}")
    out = [float(x) for x in v]
    if not all(math.isfinite(x) for x in out):
        raise TeachRunError(f"{where}: expected finite numbers, got {v!r}")
    return out


def _encode_png(rgb: np.ndarray, where: str) -> bytes:
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(np.asarray(rgb)[:, :, ::-1]))
    if not ok:
        raise TeachRunError(f"{where}: could not encode the frame as PNG")
    return buf.tobytes()


def _save_features(path: Path, features: list[Features]) -> None:
    kinds = {f.kind for f in features}
    if len(kinds) > 1:
        raise TeachRunError(f"{path}: every frame's features must be of one kind, got {sorted(kinds)}")
    kind = kinds.pop() if kinds else "sift"
    counts = np.array([len(f) for f in features], dtype=np.int64)
    arrays = {
        name: np.concatenate([getattr(f, name) for f in features]) if features else np.zeros(0)
        for name in _FEATURE_ARRAYS
    }
    np.savez_compressed(path, counts=counts, kind=np.array(kind), **arrays)


def _load_features(path: Path, n_frames: int) -> list[Features]:
    try:
        with np.load(path, allow_pickle=False) as z:
            counts = z["counts"]
            kind = str(z["kind"])
            arrays = {name: z[name] for name in _FEATURE_ARRAYS}
    except (OSError, ValueError, KeyError) as err:
        raise TeachRunError(f"{path}: not a teach-run feature file ({err})") from None
    if counts.shape != (n_frames,) or np.any(counts < 0):
        raise TeachRunError(f"{path}: expected feature counts for {n_frames} frames, got shape {counts.shape}")
    total = int(counts.sum())
    if any(len(a) != total for a in arrays.values()):
        raise TeachRunError(f"{path}: feature arrays do not hold {total} features each")
    ends = np.cumsum(counts)
    starts = ends - counts
    return [Features(**{name: arrays[name][s:e] for name in _FEATURE_ARRAYS}, kind=kind) for s, e in zip(starts, ends)]


def save_teach_run(run: TeachRun, dest: str | Path) -> Path:
    """Write ``run`` as the folder ``dest`` (replacing one that is there), atomically.

    Features (when the run carries them) go to ``features.npz``: the counts per
    frame and each attribute of :class:`~toponav.vision.features.Features`
    concatenated over the frames.
    """
    dest = Path(dest)
    if dest.exists() and not dest.is_dir():
        raise TeachRunError(f"{dest}: exists and is not a folder")
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent))
    try:
        frames: list[dict[str, Any]] = []
        if run.images is not None:
            (tmp / "frames").mkdir()
        for i in range(len(run)):
            rec: dict[str, Any] = {
                "t": float(run.t[i]),
                "odom": [float(v) for v in run.odom[i]],
                "truth": None if run.truth is None else [float(v) for v in run.truth[i]],
                "image": None,
            }
            if run.images is not None:
                rel = f"frames/{i:06d}.png"
                (tmp / rel).write_bytes(_encode_png(run.images[i], str(dest / rel)))
                rec["image"] = rel
            frames.append(rec)
        if run.features is not None:
            _save_features(tmp / FEATURES, run.features)
        doc = {
            "format": FORMAT,
            "version": VERSION,
            "camera": camera_to_json(run.camera),
            "meta": run.meta,
            "features": FEATURES if run.features is not None else None,
            "frames": frames,
            "events": [{"frame": e.frame, "t": e.t, "kind": e.kind, "value": e.value} for e in run.events],
        }
        (tmp / INDEX).write_text(json.dumps(doc, indent=1))
        os.chmod(tmp, 0o777 & ~_umask())
        old = None
        if dest.exists():
            old = dest.with_name(f".{dest.name}.old.{os.getpid()}")
            os.replace(dest, old)
        os.replace(tmp, dest)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return dest


def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


def load_teach_run(path: str | Path, *, images: bool = True) -> TeachRun:
    """Read a teach-run folder written by :func:`save_teach_run`.

    Parameters
    ----------
    path
        The folder.
    images
        Read the PNG frames (False: a run of features only, which needs the
        folder's ``features.npz``).

    Raises
    ------
    TeachRunError
        One line naming the file and what was wrong with it.
    """
    root = Path(path)
    if not root.is_dir():
        raise TeachRunError(f"{root}: no such teach-run folder")
    index = root / INDEX
    if not index.is_file():
        raise TeachRunError(f"{root}: not a teach run (no {INDEX})")
    try:
        doc = json.loads(index.read_text())
    except (OSError, UnicodeDecodeError) as err:
        raise TeachRunError(f"{index}: cannot read: {err}") from None
    except json.JSONDecodeError as err:
        raise TeachRunError(f"{index}: not valid JSON (line {err.lineno})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise TeachRunError(
            f"{index}: format: expected {FORMAT!r}, got {doc.get('format') if isinstance(doc, dict) else doc!r}"
        )
    if doc.get("version") != VERSION:
        raise TeachRunError(f"{index}: version: expected {VERSION}, got {doc.get('version')!r}")
    frames = doc.get("frames")
    if not isinstance(frames, list) or not frames:
        raise TeachRunError(f"{index}: frames: expected a non-empty list")
    t, odom, truth, imgs = [], [], [], []
    has_truth = frames[0].get("truth") is not None if isinstance(frames[0], dict) else False
    for i, fr in enumerate(frames):
        where = f"{index}: frames[{i}]"
        if not isinstance(fr, dict):
            raise TeachRunError(f"{where}: expected a mapping")
        tv = fr.get("t")
        if not isinstance(tv, (int, float)) or not math.isfinite(tv):
            raise TeachRunError(f"{where}.t: expected a finite time [s], got {tv!r}")
        t.append(float(tv))
        odom.append(_floats(fr.get("odom"), 3, f"{where}.odom"))
        if has_truth:
            truth.append(_floats(fr.get("truth"), 3, f"{where}.truth"))
        if images:
            rel = fr.get("image")
            if not isinstance(rel, str):
                raise TeachRunError(f"{where}.image: expected the frame's PNG path, got {rel!r}")
            file = root / rel
            data = cv2.imread(str(file), cv2.IMREAD_COLOR) if file.is_file() else None
            if data is None:
                raise TeachRunError(f"{file}: missing or not a readable image (frame {i})")
            imgs.append(np.ascontiguousarray(data[:, :, ::-1]))
    if imgs and any(im.shape != imgs[0].shape for im in imgs):
        bad = next(i for i, im in enumerate(imgs) if im.shape != imgs[0].shape)
        raise TeachRunError(f"{root / frames[bad]['image']}: expected a {imgs[0].shape} frame, got {imgs[bad].shape}")
    features = None
    if doc.get("features"):
        features = _load_features(root / str(doc["features"]), len(frames))
    elif not images:
        raise TeachRunError(f"{root}: the run keeps no features ({FEATURES}); read it with its images")
    events = []
    raw_events = doc.get("events", [])
    if not isinstance(raw_events, list):
        raise TeachRunError(f"{index}: events: expected a list")
    for i, ev in enumerate(raw_events):
        if not isinstance(ev, dict) or not isinstance(ev.get("frame"), int) or not isinstance(ev.get("value"), str):
            raise TeachRunError(f"{index}: events[{i}]: expected {{frame: int, t, kind, value: str}}, got {ev!r}")
        events.append(TeachEvent(int(ev["frame"]), float(ev.get("t", 0.0)), str(ev.get("kind", "place")), ev["value"]))
    meta = doc.get("meta") or {}
    if not isinstance(meta, dict):
        raise TeachRunError(f"{index}: meta: expected a mapping")
    try:
        return TeachRun(
            t=np.array(t),
            odom=np.array(odom),
            images=imgs if images else None,
            truth=np.array(truth) if has_truth else None,
            events=tuple(events),
            camera=camera_from_json(doc.get("camera"), str(index)),
            features=features,
            meta=meta,
        )
    except TeachRunError as err:
        raise TeachRunError(f"{index}: {err}") from None


__all__ = ["FORMAT", "VERSION", "is_teach_run", "load_teach_run", "save_teach_run"]
