"""The ROS 2 tests run only with the ``ros`` extra installed; each uses its own ROS domain id."""

from __future__ import annotations

import pytest

from toponav.ros import available

HAVE_ROS = available()


def pytest_collection_modifyitems(config, items):
    skip = pytest.mark.skip(reason='needs the ros extra (pip install "toponav[ros]")')
    for item in items:
        if item.get_closest_marker("ros") is not None and not HAVE_ROS:
            item.add_marker(skip)
