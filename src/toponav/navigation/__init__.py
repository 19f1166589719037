"""toponav.navigation."""
