"""toponav.control."""
