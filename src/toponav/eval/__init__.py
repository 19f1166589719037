"""toponav.eval."""
