"""Core: SE(2) algebra, shared types, errors, randomness and registries."""

from toponav.core.errors import (
    ConfigError,
    LocalizationLost,
    MapFormatError,
    NoRoute,
    ScenarioError,
    ToponavError,
    UnknownName,
    UnknownPlace,
)
from toponav.core.registry import Registry
from toponav.core.rng import make_rng, spawn_rngs
from toponav.core.se2 import compose, inverse, relative, transform_points, wrap_angle
from toponav.core.types import (
    Command,
    Event,
    LaserScan,
    LidarSpec,
    NavState,
    NavStatus,
    Observation,
    RobotSpec,
)

__all__ = [
    "Command",
    "ConfigError",
    "Event",
    "LaserScan",
    "LidarSpec",
    "LocalizationLost",
    "MapFormatError",
    "NavState",
    "NavStatus",
    "NoRoute",
    "Observation",
    "Registry",
    "RobotSpec",
    "ScenarioError",
    "ToponavError",
    "UnknownName",
    "UnknownPlace",
    "compose",
    "inverse",
    "make_rng",
    "relative",
    "spawn_rngs",
    "transform_points",
    "wrap_angle",
]
