"""Control: path following and local collision-free velocity selection."""

from toponav.control.dwa import DWAConfig, DWAResult, DynamicWindow
from toponav.control.follower import PurePursuit, PurePursuitConfig

__all__ = ["DWAConfig", "DWAResult", "DynamicWindow", "PurePursuit", "PurePursuitConfig"]
