"""Navigation: the Navigator protocol and one navigator per method.

Importing this package registers every built-in method in :data:`NAVIGATORS`.
"""

from toponav.navigation.base import (
    NAVIGATORS,
    Goal,
    Navigator,
    Prior,
    StartHint,
    build_config,
    make_navigator,
    register_navigator,
)
from toponav.navigation.image_mcl import ImageMCLNavConfig, ImageMCLNavigator
from toponav.navigation.metric import MetricConfig, MetricNavigator
from toponav.navigation.place_graph import PlaceGraphConfig, PlaceGraphNavigator
from toponav.navigation.qualitative import QualitativeConfig, QualitativeNavigator
from toponav.navigation.sketch import SketchConfig, SketchNavigator
from toponav.navigation.topometric import TopometricConfig, TopometricNavigator

__all__ = [
    "NAVIGATORS",
    "Goal",
    "ImageMCLNavConfig",
    "ImageMCLNavigator",
    "MetricConfig",
    "MetricNavigator",
    "Navigator",
    "PlaceGraphConfig",
    "PlaceGraphNavigator",
    "Prior",
    "QualitativeConfig",
    "QualitativeNavigator",
    "SketchConfig",
    "SketchNavigator",
    "StartHint",
    "TopometricConfig",
    "TopometricNavigator",
    "build_config",
    "make_navigator",
    "register_navigator",
]
