"""toponav.planning."""
