"""toponav: navigation on maps that are not metrically right."""

__version__ = "0.1.0"

__all__ = ["__version__"]
