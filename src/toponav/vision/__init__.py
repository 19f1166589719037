"""toponav.vision."""
