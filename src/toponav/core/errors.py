"""Typed failures under one root.

Every error carries a message a user can act on: which file, which field, what
was expected. The CLI prints ``str(err)`` as one line and exits non-zero.
"""

from __future__ import annotations


class ToponavError(Exception):
    """Root of every error toponav raises on purpose."""


class ConfigError(ToponavError, ValueError):
    """A configuration value is out of range or of the wrong type."""


class MapFormatError(ToponavError):
    """A map file (ROS YAML, image, TopoMap JSON, ...) cannot be read as claimed."""


class FloorPlanError(MapFormatError):
    """A floor plan cannot be turned into a navigable map: no free space, an implausible scale,
    places outside the building or not connected to each other."""


class ScenarioError(ToponavError):
    """A scenario file is malformed: names the file, the field and what was expected."""


class UnknownName(ToponavError, KeyError):
    """A name was looked up in a registry that does not hold it."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class UnknownPlace(UnknownName):
    """A place name that the map does not know."""


class NoRoute(ToponavError):
    """No path connects the requested start and goal."""


class LocalizationLost(ToponavError):
    """The localizer cannot tell where the robot is."""


class OutputError(ToponavError):
    """An output path cannot be written: its folder is missing or read-only, or it names a folder."""


class TeachRunError(MapFormatError):
    """A teach run (a folder, a bag or the arrays of one) is malformed: names what and where."""
