"""toponav.topology."""
