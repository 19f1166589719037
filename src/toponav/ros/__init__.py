"""toponav on ROS 2: every navigation method as a node, the simulator as a robot, recording to bags.

Needs the ``ros`` extra (``pip install "toponav[ros]"``: rclpy, Fast DDS and the
standard message packages, no ROS installation). The modules that import
rclpy are :mod:`toponav.ros.node` (the navigator node),
:mod:`toponav.ros.sim_node` (the simulated robot and the referee that runs a
scenario's tasks through a node), :mod:`toponav.ros.record` (a bag recorder)
and :mod:`toponav.ros.messages` (conversions); :mod:`toponav.ros.setup` and
:mod:`toponav.ros.assembler` do not, so input is checked before ROS starts.
This package sits on the top layer with the CLI: nothing below it imports
rclpy (an import-linter contract).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from toponav.core.errors import ToponavError

INSTALL_HINT = 'pip install "toponav[ros]"'


def require_rclpy() -> None:
    """Raise one clear :class:`ToponavError` when rclpy (or its DDS layer) is not importable."""
    try:
        import rclpy  # noqa: F401
        import rosgraph_msgs.msg  # noqa: F401
        import visualization_msgs.msg  # noqa: F401
    except ImportError as err:
        raise ToponavError(f"the ROS 2 commands need the `ros` extra ({INSTALL_HINT}): {err}") from None


def available() -> bool:
    """True when rclpy and the message packages import."""
    try:
        require_rclpy()
    except ToponavError:
        return False
    return True


def init(ros_args: list[str]) -> None:
    """Start rclpy with the command line's ROS arguments (``--ros-args ...``)."""
    require_rclpy()
    import rclpy

    try:
        rclpy.init(args=["toponav", *ros_args])
    except Exception as err:  # rclpy raises its own types for bad --ros-args
        raise ToponavError(f"--ros-args: {err}") from None


def shutdown() -> None:
    """Stop rclpy if it is still running (a signal may have stopped it already)."""
    import rclpy

    if rclpy.ok():
        rclpy.shutdown()


@contextmanager
def session(ros_args: list[str]) -> Iterator[None]:
    """rclpy started for the block and stopped after it. A signal (Ctrl-C, SIGTERM) shuts the context
    down under the running code: whatever that code then raises, it leaves as a KeyboardInterrupt
    (the CLI's "interrupted"), never a traceback."""
    init(ros_args)
    import rclpy

    try:
        yield
    except (KeyboardInterrupt, ToponavError):
        raise
    except Exception:
        if not rclpy.ok():
            raise KeyboardInterrupt from None
        raise
    finally:
        shutdown()
