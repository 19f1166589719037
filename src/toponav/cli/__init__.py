"""The ``toponav`` command."""
