"""toponav.localization."""
