"""The TeachRun data type: validation, segments, place names."""

import numpy as np
import pytest

from toponav.core.errors import TeachRunError
from toponav.core.teach import PLACE, TeachEvent, TeachRun


def _run(**kw):
    k = 6
    args = dict(
        t=np.arange(k) * 0.2,
        odom=np.column_stack([np.arange(k) * 0.1, np.zeros(k), np.zeros(k)]),
        images=[np.zeros((8, 16, 3), np.uint8)] * k,
        events=(TeachEvent(0, 0.0, PLACE, "a"), TeachEvent(3, 0.6, PLACE, "b"), TeachEvent(5, 1.0, PLACE, "a")),
    )
    args.update(kw)
    return TeachRun(**args)


def test_segments_and_names():
    run = _run()
    assert len(run) == 6 and run.place_names() == ["a", "b"]
    segs = run.segments()
    assert [(s.source, s.target, s.first, s.last) for s in segs] == [("a", "b", 0, 3), ("b", "a", 3, 5)]
    assert list(segs[1].frames) == [3, 4, 5]
    assert np.isclose(run.odometry_travel()[-1], 0.5)
    assert run.frame_at(0.65) == 3 and run.frame_at(-1.0) == 0


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(t=np.array([0.0, 0.2, 0.2, 0.6, 0.8, 1.0])), "strictly increasing"),
        (dict(odom=np.zeros((5, 3))), r"\(6, 3\)"),
        (dict(images=None), "images or features"),
        (dict(images=[np.zeros((8, 16, 3), np.uint8)] * 5), "6 frames but 5 images"),
        (dict(events=(TeachEvent(9, 0.0, PLACE, "a"),)), "frame 9"),
        (dict(events=(TeachEvent(3, 0.0, PLACE, "a"), TeachEvent(1, 0.0, PLACE, "b"))), "frame order"),
        (dict(truth=np.zeros((2, 3))), "true poses"),
    ],
)
def test_invalid_runs_say_what_is_wrong(change, message):
    with pytest.raises(TeachRunError, match=message):
        _run(**change)
