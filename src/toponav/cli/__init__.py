"""toponav.cli."""
