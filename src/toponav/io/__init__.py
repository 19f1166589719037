"""toponav.io."""
