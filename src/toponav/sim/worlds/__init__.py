"""Generated office buildings and the bundled worlds made from them.

Regenerate the bundled worlds with ``python -m toponav.sim.worlds.bundle``.
"""

from toponav.sim.worlds.catalog import WorldInfo, export_world, list_worlds, world_path
from toponav.sim.worlds.generators import (
    GENERATORS,
    PLACE_CLEARANCE,
    RESOLUTION,
    ROBOT_RADIUS,
    GeneratedWorld,
    WorldGenerationError,
    check_world,
    generate,
    office_comb,
    office_loop,
    office_open,
)

_BUNDLE_NAMES = ("export_generated", "regenerate", "scenario_dict")


def __getattr__(name: str):
    # Imported on first use, so that ``python -m toponav.sim.worlds.bundle`` runs the module cleanly.
    if name in _BUNDLE_NAMES:
        from toponav.sim.worlds import bundle

        return getattr(bundle, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "GENERATORS",
    "PLACE_CLEARANCE",
    "RESOLUTION",
    "ROBOT_RADIUS",
    "GeneratedWorld",
    "WorldGenerationError",
    "WorldInfo",
    "check_world",
    "export_generated",
    "export_world",
    "generate",
    "list_worlds",
    "office_comb",
    "office_loop",
    "office_open",
    "regenerate",
    "scenario_dict",
    "world_path",
]
