"""toponav.viz."""
