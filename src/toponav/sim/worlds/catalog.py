"""The bundled worlds: list them, find their files, copy them out."""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import yaml

from toponav.core.errors import UnknownName

DATA_DIR = Path(__file__).resolve().parent / "data"
"""Where the bundled worlds live (package data)."""
WORLD_FILES = (
    "world.yaml",
    "world.pgm",
    "plan.yaml",
    "plan.pgm",
    "places.yaml",
    "scenario.yaml",
    "demo.yaml",
)
"""The files of every bundled world."""


@dataclass(frozen=True)
class WorldInfo:
    """A bundled world: its name, one-line description and folder."""

    name: str
    description: str
    path: Path


def _folders() -> dict[str, Path]:
    if not DATA_DIR.is_dir():
        return {}
    return {p.name: p for p in sorted(DATA_DIR.iterdir()) if (p / "scenario.yaml").is_file()}


def list_worlds() -> list[WorldInfo]:
    """Every bundled world, sorted by name."""
    out = []
    for name, path in _folders().items():
        with open(path / "scenario.yaml", encoding="utf-8") as f:
            doc = yaml.safe_load(f) or {}
        out.append(WorldInfo(name, str(doc.get("description", "")), path))
    return out


def world_path(name: str) -> Path:
    """The folder of the bundled world ``name``.

    Raises
    ------
    UnknownName
        With the known names, when there is no such world.
    """
    folders = _folders()
    if name not in folders:
        known = ", ".join(folders) or "none"
        raise UnknownName(f"unknown bundled world {name!r}; known: {known}")
    return folders[name]


def export_world(name: str, dest_dir: str | Path) -> Path:
    """Copy the files of the bundled world ``name`` into ``dest_dir`` (created if needed).

    Returns
    -------
    pathlib.Path
        The copied ``scenario.yaml``, ready to run or to edit.
    """
    src = world_path(name)
    dest = Path(dest_dir)
    dest.mkdir(parents=True, exist_ok=True)
    for fname in WORLD_FILES:
        shutil.copyfile(src / fname, dest / fname)
    return dest / "scenario.yaml"
