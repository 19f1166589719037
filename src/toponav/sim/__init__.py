"""toponav.sim."""
