import pytest

from toponav.core import Registry, UnknownName, make_rng, spawn_rngs
from toponav.core.errors import ConfigError, ToponavError
from toponav.core.types import LidarSpec, NavState, NavStatus, RobotSpec


def test_registry_register_get_and_unknown():
    reg = Registry("widget")

    @reg.register("a")
    def a():
        return 1

    assert reg.get("a") is a
    assert "a" in reg and reg.names() == ["a"]
    with pytest.raises(UnknownName, match="unknown widget 'b'; known: a"):
        reg.get("b")
    with pytest.raises(ValueError):
        reg.add("a", a)


def test_errors_share_one_root():
    assert issubclass(UnknownName, ToponavError)
    assert str(UnknownName("x y")) == "x y"


def test_spawned_streams_are_reproducible_and_distinct():
    a1, b1 = spawn_rngs(7, 2)
    a2, b2 = spawn_rngs(7, 2)
    x = a1.random(5)
    np.testing.assert_array_equal(x, a2.random(5))
    assert not np.allclose(b1.random(5), x)
    assert make_rng(3).random() == make_rng(3).random()


def test_specs_validate():
    with pytest.raises(ConfigError, match="radius"):
        RobotSpec(radius=-1)
    with pytest.raises(ConfigError, match="fov_deg"):
        LidarSpec(fov_deg=400)
    ang = LidarSpec(beams=5, fov_deg=180).beam_angles()
    np.testing.assert_allclose(ang, np.linspace(-np.pi / 2, np.pi / 2, 5))
    full = LidarSpec(beams=4, fov_deg=360).beam_angles()
    assert len(np.unique(np.round(np.mod(full, 2 * np.pi), 9))) == 4


def test_status_helpers():
    assert NavStatus.failed("x").done and NavStatus.succeeded().done
    assert not NavStatus.lost().done and NavStatus.lost().state is NavState.LOST


import numpy as np  # noqa: E402
