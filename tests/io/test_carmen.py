"""CARMEN log reader: every line type, the beam-angle conventions, no-return codes, bad input."""

from __future__ import annotations

import gzip
import math
from pathlib import Path

import numpy as np
import pytest

from toponav.core.errors import ConfigError, MapFormatError
from toponav.io.carmen import flaser_angles, read_carmen
from toponav.io.logs import read_log

SHARED_DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
RADISH = SHARED_DATA / "radish-carmen-corrected"
needs_data = pytest.mark.skipif(not SHARED_DATA.is_dir(), reason="../shared/data is absent")


def fl(ranges, pose=(1.0, 2.0, 0.5), odom=None, t=10.0, kind="FLASER", host=True) -> str:
    odom = pose if odom is None else odom
    r = " ".join(f"{v:.2f}" for v in ranges)
    tail = f" nohost {t:.6f}" if host else ""
    p = " ".join(f"{v:.6f}" for v in (*pose, *odom))
    return f"{kind} {len(ranges)} {r} {p} {t:.6f}{tail}"


def robotlaser(ranges, start=-1.570796, res=0.008727, max_range=80.0, laser=(1, 2, 0.1), robot=(1, 2, 0.1),
               t=5.0, kind="ROBOTLASER1", remissions=()) -> str:  # fmt: skip
    r = " ".join(f"{v:.2f}" for v in ranges)
    rem = " ".join(f"{v:.1f}" for v in remissions)
    head = f"{kind} 0 {start} {math.pi:.6f} {res} {max_range} 0.01 0 {len(ranges)} {r} {len(remissions)}"
    if rem:
        head += " " + rem
    poses = " ".join(f"{v:.6f}" for v in (*laser, *robot))
    return f"{head} {poses} 0.3 0.1 0.5 0.3 0.0 {t:.6f} b21 {t:.6f}"


def write(tmp_path: Path, name: str, lines, compress: bool = False) -> Path:
    text = "\n".join(lines) + "\n"
    p = tmp_path / name
    if compress:
        p.write_bytes(gzip.compress(text.encode()))
    else:
        p.write_text(text)
    return p


RANGES = [1.0 + 0.01 * i for i in range(180)]


# -- beam angles -----------------------------------------------------------------------


@pytest.mark.parametrize(
    "n, first, last",
    [(180, -90.0, 89.0), (181, -90.0, 90.0), (360, -90.0, 89.5), (361, -90.0, 90.0), (401, -50.0, 50.0),
     (400, -50.0, 49.75), (91, -90.0, 90.0)],
)  # fmt: skip
def test_flaser_angle_convention_by_beam_count(n, first, last):
    a = np.rad2deg(flaser_angles(n))
    assert a.shape == (n,)
    assert a[0] == pytest.approx(first, abs=1e-9)
    assert a[-1] == pytest.approx(last, abs=1e-9)
    assert np.all(np.diff(a) > 0)  # counter-clockwise, right to left


# -- line types ----------------------------------------------------------------------


def test_flaser_odom_param_and_comments(tmp_path):
    lines = [
        "# message formats defined: PARAM SYNC ODOM FLASER RLASER TRUEPOS",
        "PARAM robot_frontlaser_offset 0.0 nohost 0",
        "PARAM robot_use_laser on nohost 0",
        "ODOM 0.5 0.25 0.1 0.3 0.0 0.0 9.5 nohost 9.5",
        fl(RANGES, pose=(1.0, 2.0, 0.5), t=10.0),
        "NEFF 30",
        "",
        fl(RANGES, pose=(1.5, 2.0, 0.6), t=11.0, host=False),
        "ODOM 1.5 2.0 0.6 0.3 0.0 0.0 11.5 nohost 11.5",
    ]
    log = read_carmen(write(tmp_path, "mini.log", lines), poses="raw")
    assert len(log) == 2
    np.testing.assert_allclose(log.t, [10.0, 11.0])
    np.testing.assert_allclose(log.odom, [[1.0, 2.0, 0.5], [1.5, 2.0, 0.6]])
    assert log.reference is None
    np.testing.assert_allclose(log.odom_t, [9.5, 11.5])
    np.testing.assert_allclose(log.odom_stream[0], [0.5, 0.25, 0.1])
    assert log.params == {"robot_frontlaser_offset": "0.0", "robot_use_laser": "on"}
    scan = log.scans[0]
    np.testing.assert_allclose(scan.ranges, RANGES, atol=1e-12)
    np.testing.assert_allclose(scan.angles, flaser_angles(180))
    np.testing.assert_array_equal(scan.T_base_laser, [0.0, 0.0, 0.0])
    r = log.report
    assert r.counts["FLASER"] == 2 and r.counts["ODOM"] == 2 and r.counts["PARAM"] == 2
    assert r.counts["#"] == 1 and r.counts[""] == 1
    assert r.ignored["NEFF"] == 1 and r.n_unknown == 0 and r.n_malformed == 0
    assert r.lines == len(lines)
    assert not r.truncated


def test_fixed_laser_offset_from_the_two_pose_fields(tmp_path):
    from toponav.core.se2 import compose

    robots = [(1.0, 2.0, 0.5), (2.0, 2.5, -1.0), (3.0, 1.0, 2.5)]
    lines = [fl(RANGES, pose=tuple(compose(np.array(r), [0.2, 0.05, 0.1])), odom=r, t=i) for i, r in enumerate(robots)]
    log = read_carmen(write(tmp_path, "offset.log", lines), poses="raw")
    np.testing.assert_allclose(log.scans[0].T_base_laser, [0.2, 0.05, 0.1], atol=1e-5)
    np.testing.assert_allclose(log.odom, robots)


def test_disagreeing_pose_fields_give_corrected_reference(tmp_path):
    lines = [
        "PARAM robot_frontlaser_offset 0.1 nohost 0",
        fl(RANGES, pose=(10.0, 5.0, 0.0), odom=(0.0, 0.0, 0.0), t=1.0),
        fl(RANGES, pose=(11.0, 5.0, 0.3), odom=(1.2, 0.1, 0.25), t=2.0),
    ]
    log = read_carmen(write(tmp_path, "mixed.log", lines))
    assert log.has_reference
    np.testing.assert_allclose(log.scans[0].T_base_laser, [0.1, 0.0, 0.0])
    np.testing.assert_allclose(log.odom[1], [1.2, 0.1, 0.25])
    # the laser-pose field moved back to base_link by the 0.1 m offset
    np.testing.assert_allclose(log.reference[0], [9.9, 5.0, 0.0], atol=1e-9)
    assert any("disagree" in n for n in log.report.notes)


def test_poses_auto_uses_the_file_name(tmp_path):
    lines = [fl(RANGES, t=1.0), fl(RANGES, pose=(2.0, 2.0, 0.5), t=2.0)]
    corrected = read_carmen(write(tmp_path, "lab-corrected.log", lines))
    raw = read_carmen(write(tmp_path, "lab.log", lines))
    assert corrected.has_reference and not raw.has_reference
    np.testing.assert_allclose(corrected.reference, corrected.odom)
    forced = read_carmen(write(tmp_path, "lab2.log", lines), poses="corrected")
    assert forced.has_reference


def test_rlaser_is_the_rear_laser(tmp_path):
    lines = [fl(RANGES, t=1.0), fl(RANGES[:90], t=1.1, kind="RLASER")]
    p = write(tmp_path, "two.log", lines)
    front = read_carmen(p)
    rear = read_carmen(p, laser="rear")
    assert front.scans[0].ranges.size == 180 and front.report.ignored["RLASER"] == 1
    assert rear.scans[0].ranges.size == 90 and rear.report.ignored["FLASER"] == 1
    with pytest.raises(ConfigError):
        read_carmen(p, laser="left")


def test_robotlaser1_angles_offset_and_max_range(tmp_path):
    ranges = [2.0] * 359 + [81.91, 80.0]
    lines = [
        robotlaser(ranges, laser=(1.1, 2.0, 0.0), robot=(1.0, 2.0, 0.0), t=5.0, remissions=(0.5, 0.7)),
        robotlaser(ranges, laser=(2.0, 3.1, math.pi / 2), robot=(2.0, 3.0, math.pi / 2), t=6.0),
    ]
    log = read_carmen(write(tmp_path, "rl.log", lines), poses="raw")
    s = log.scans[0]
    assert s.ranges.size == 361
    assert s.angles[0] == pytest.approx(-1.570796)
    assert s.angles[1] - s.angles[0] == pytest.approx(0.008727)
    np.testing.assert_allclose(s.T_base_laser, [0.1, 0.0, 0.0], atol=1e-6)
    assert s.range_max == pytest.approx(80.0)
    assert s.valid().sum() == 359  # 81.91 and 80.0 are no returns
    assert np.all(s.ranges[-2:] == s.range_max)
    np.testing.assert_allclose(log.t, [5.0, 6.0])
    assert log.report.counts["ROBOTLASER1"] == 2


def test_robotlaser_wins_over_flaser_in_one_log(tmp_path):
    lines = [robotlaser([2.0] * 181, t=1.0), fl([2.0] * 181, pose=(1, 2, 0.1), t=1.0)]
    log = read_carmen(write(tmp_path, "both.log", lines))
    assert len(log) == 1 and log.report.counts["FLASER"] == 1
    assert any("skipped" in n for n in log.report.notes)


# -- no-return codes -------------------------------------------------------------------


def test_sick_no_return_codes(tmp_path):
    ranges = list(RANGES)
    ranges[10] = 81.83
    ranges[20] = 81.91
    log = read_carmen(write(tmp_path, "nr.log", [fl(ranges), fl(RANGES, t=11.0)]))
    s = log.scans[0]
    assert s.range_max == 80.0 and log.report.no_return_range == 80.0
    assert s.ranges[10] == s.range_max and s.ranges[20] == s.range_max
    assert not s.valid()[10] and s.valid().sum() == 178


def test_cluster_of_largest_readings_is_the_no_return_code(tmp_path):
    # the 50 m code of some Radish logs: a big share of readings sits at the maximum
    ranges = [3.0 + 0.01 * i for i in range(150)] + [50.0] * 30
    log = read_carmen(write(tmp_path, "fifty.log", [fl(ranges), fl(ranges, t=11.0)]))
    assert log.scans[0].range_max == pytest.approx(49.75)
    assert log.scans[0].valid().sum() == 150
    # without such a cluster every reading is a return
    plain = read_carmen(write(tmp_path, "plain.log", [fl(RANGES), fl(RANGES, t=11.0)]))
    assert plain.report.no_return_range is None
    assert plain.scans[0].valid().all()
    explicit = read_carmen(write(tmp_path, "plain2.log", [fl(RANGES)]), no_return=2.0)
    assert explicit.scans[0].valid().sum() == 100


# -- bad input ------------------------------------------------------------------------


def test_malformed_lines_are_counted_not_fatal(tmp_path):
    good = fl(RANGES, t=1.0)
    bad_short = fl(RANGES, t=2.0).rsplit(" ", 6)[0]  # pose fields cut off
    bad_number = good.replace(" 1.05 ", " 1.0x5 ", 1)
    lines = [
        good,
        bad_short,
        bad_number,
        "FLASER abc 1 2 3",
        "FLASER",
        "FLASER 0 1 2 3 4 5 6 7",
        "ROBOTLASER1 0 -1.57 3.14",
        "ODOM 1 2 3",
        "ODOM 1 2 x 0 0 0 5 nohost 5",
        "PARAM lonely",
        "GPSFIX 1 2 3",
        "GPSFIX 4 5 6",
        "BOGUS",
        fl(RANGES, t=3.0),
    ]
    log = read_carmen(write(tmp_path, "bad.log", lines))
    r = log.report
    assert len(log) == 2
    np.testing.assert_allclose(log.t, [1.0, 3.0])
    assert r.malformed["FLASER"] == 5
    assert r.malformed["ROBOTLASER1"] == 1
    assert r.malformed["ODOM"] == 2
    assert r.malformed["PARAM"] == 1
    assert r.unknown == {"GPSFIX": 2, "BOGUS": 1}
    assert r.n_malformed == 9
    assert [n for n, _ in r.examples][:3] == [2, 3, 4]
    assert "non-numeric" in r.examples[1][1]
    d = r.to_dict()
    assert d["malformed"]["FLASER"] == 5 and d["unknown"]["GPSFIX"] == 2
    assert "malformed" in r.summary()


def test_nothing_usable_is_an_error_naming_the_file(tmp_path):
    empty = tmp_path / "empty.log"
    empty.write_text("")
    with pytest.raises(MapFormatError, match="empty.log"):
        read_carmen(empty)
    junk = write(tmp_path, "junk.log", ["FLASER 3 1 2", "ODOM 1 2 3 0 0 0 1 h 1", "# nothing else"])
    with pytest.raises(MapFormatError, match="junk.log.*1 malformed"):
        read_carmen(junk)
    with pytest.raises(MapFormatError, match="missing.log"):
        read_carmen(tmp_path / "missing.log")
    empty_gz = tmp_path / "empty.log.gz"
    empty_gz.write_bytes(gzip.compress(b""))
    with pytest.raises(MapFormatError):
        read_carmen(empty_gz)


def test_gzip_plain_truncated_and_corrupt(tmp_path):
    rng = np.random.default_rng(0)
    lines = [fl(rng.uniform(0.5, 20.0, 180), pose=(0.1 * i, 0.0, 0.0), t=float(i)) for i in range(40)]
    full = read_carmen(write(tmp_path, "z.log.gz", lines, compress=True))
    assert len(full) == 40 and not full.report.truncated
    data = (tmp_path / "z.log.gz").read_bytes()
    cut = tmp_path / "cut.log.gz"
    cut.write_bytes(data[: len(data) * 2 // 3])
    part = read_carmen(cut)
    assert part.report.truncated
    assert 0 < len(part) < 40
    np.testing.assert_allclose(part.t, np.arange(len(part)))  # the scans before the damage are intact
    assert part.report.malformed["partial"] == 1  # the line cut in two is dropped
    assert "truncated" in part.report.summary()
    corrupt = tmp_path / "corrupt.log.gz"
    mid = len(data) // 2
    corrupt.write_bytes(data[:mid] + bytes(100) + data[mid + 100 :])
    bad = read_carmen(corrupt)
    assert bad.report.corrupt and not bad.report.truncated and any("corrupt" in n for n in bad.report.notes)
    assert "corrupt at byte" in bad.report.summary() and "truncated" not in bad.report.summary()
    assert 0 < len(bad) < 40
    np.testing.assert_allclose(bad.t, np.arange(len(bad)))
    head_only = tmp_path / "head.log.gz"
    head_only.write_bytes(data[:30])
    with pytest.raises(MapFormatError, match="head.log.gz.*truncated"):
        read_carmen(head_only)


def test_concatenated_gzip_members_and_crlf(tmp_path):
    a = "\r\n".join(fl(RANGES, t=float(i)) for i in range(3)) + "\r\n"
    b = "\r\n".join(fl(RANGES, t=float(i)) for i in range(3, 5)) + "\r\n"
    p = tmp_path / "multi.log.gz"
    p.write_bytes(gzip.compress(a.encode()) + gzip.compress(b.encode()))
    log = read_carmen(p)
    assert len(log) == 5 and log.report.n_malformed == 0 and not log.report.truncated


def test_nonmonotonic_times_are_counted_and_order_kept(tmp_path):
    lines = [fl(RANGES, pose=(float(i), 0, 0), t=t) for i, t in enumerate([5.0, 6.0, 6.0, 4.0, 7.0])]
    log = read_carmen(write(tmp_path, "time.log", lines))
    assert log.report.nonmonotonic_times == 2
    np.testing.assert_allclose(log.odom[:, 0], [0, 1, 2, 3, 4])


def test_max_scans_and_head(tmp_path):
    lines = [fl(RANGES, t=float(i)) for i in range(10)] + ["ODOM 0 0 0 0 0 0 100 h 100"]
    p = write(tmp_path, "ten.log", lines)
    log = read_carmen(p, max_scans=4)
    assert len(log) == 4 and any("excerpt" in n for n in log.report.notes)
    whole = read_carmen(p)
    h = whole.head(3)
    assert len(h) == 3 and h.odom_stream.shape == (0, 3)
    assert len(list(h.observations())) == 3
    with pytest.raises(ConfigError):
        read_carmen(p, max_scans=0)


# -- the real logs ----------------------------------------------------------------------


@needs_data
@pytest.mark.realdata
@pytest.mark.parametrize(
    "name, beams, no_return",
    [("intel", 180, 80.0), ("freiburg-079", 360, 80.0), ("csail", 361, 80.0), ("aces", 180, 49.75)],
)
def test_radish_corrected_excerpts(name, beams, no_return):
    log = read_log(RADISH / f"{name}-corrected.log.gz", max_scans=30)
    assert len(log) == 30 and log.has_reference
    assert {s.ranges.size for s in log.scans} == {beams}
    assert log.report.n_malformed == 0 and log.report.n_unknown == 0 and not log.report.truncated
    assert log.report.no_return_range == pytest.approx(no_return)
    np.testing.assert_array_equal(log.scans[0].T_base_laser, 0.0)
    # the corrected trajectory moves in small steps
    step = np.hypot(*np.diff(log.reference[:, :2], axis=0).T)
    assert step.max() < 2.0


@needs_data
@pytest.mark.realdata
def test_every_radish_log_parses_cleanly():
    for p in sorted(RADISH.glob("*-corrected.log.gz")):
        log = read_log(p, max_scans=5)
        assert log.report.n_malformed == 0 and log.report.n_unknown == 0, p.name
        assert log.has_reference, p.name


@needs_data
@pytest.mark.realdata
def test_raw_clf_and_course_robotlaser_log():
    clf = read_log(SHARED_DATA / "slam-benchmark-mit-csail" / "mit-csail.clf", max_scans=50)
    assert not clf.has_reference and clf.scans[0].ranges.size == 361
    assert clf.odom[0, 0] > 500.0  # raw odometry frame, x about 576 m
    assert clf.report.counts["#"] == 3
    course = read_log(SHARED_DATA / "freiburg-course-csail" / "csail.log", poses="corrected", max_scans=50)
    assert course.has_reference and course.report.counts["ROBOTLASER1"] == 50
    s = course.scans[0]
    assert s.angles[0] == pytest.approx(-1.570796) and s.angles[-1] == pytest.approx(1.570796 + 0.000924, abs=1e-3)


def test_reference_from_another_log_and_subset(tmp_path):
    raw = write(tmp_path, "raw.log", [fl(RANGES, pose=(100.0 + i, 0.0, 0.0), t=float(i)) for i in range(6)])
    corr = write(tmp_path, "run.log", [fl(RANGES, pose=(float(i), 5.0, 0.1), t=float(i)) for i in (1, 3, 5)])
    log = read_carmen(raw, poses="raw").with_reference_from(read_carmen(corr, poses="corrected"))
    ok = np.all(np.isfinite(log.reference), axis=1)
    np.testing.assert_array_equal(ok, [False, True, False, True, False, True])
    np.testing.assert_allclose(log.reference[3], [3.0, 5.0, 0.1])
    assert log.odom[3, 0] == 103.0  # the log's own odometry is kept
    assert any("reference poses of 3 scans" in n for n in log.report.notes)
    part = log.subset(2, 4)
    assert len(part) == 2 and np.isnan(part.reference[0, 0]) and part.reference[1, 0] == 3.0
    late = write(tmp_path, "late.log", [fl(RANGES, t=50.0)])
    with pytest.raises(MapFormatError, match="no time stamp matches"):
        log.with_reference_from(read_carmen(late, poses="corrected"))
    with pytest.raises(MapFormatError, match="no reference"):
        log.with_reference_from(read_carmen(late, poses="raw"))


def _flip_bit(data: bytes, at: int) -> bytes:
    b = bytearray(data)
    b[at] ^= 0x10
    return bytes(b)


def test_bit_flipped_gzip_is_corruption_and_most_lost_is_an_error(tmp_path):
    from toponav.io.logs import read_log

    rng = np.random.default_rng(1)
    lines = [fl(rng.uniform(0.5, 20.0, 180), pose=(0.1 * i, 0.0, 0.0), t=float(i)) for i in range(300)]
    data = write(tmp_path, "z.log.gz", lines, compress=True).read_bytes()
    early = tmp_path / "early.log.gz"
    for at in range(len(data) // 20, len(data) // 4):  # a flip the decoder notices (some decode silently)
        early.write_bytes(_flip_bit(data, at))
        r = read_carmen(early).report
        if r.corrupt:
            break
    assert r.corrupt and not r.truncated and r.lost_share() > 0.5
    with pytest.raises(MapFormatError, match=r"early.log.gz: gzip stream corrupt at byte \d+ of \d+: only \d+ scans"):
        read_log(early)
    with pytest.raises(MapFormatError, match="--allow-partial"):
        read_log(early)
    part = read_log(early, allow_partial=True)
    assert 0 < len(part) < 150
    late = tmp_path / "late.log.gz"
    late.write_bytes(_flip_bit(data, len(data) - 7))  # the CRC-32: everything decodes, the check fails
    log = read_log(late)
    assert log.report.corrupt and len(log) >= 270 and log.report.lost_share() < 0.5


def test_most_lines_malformed_is_an_error(tmp_path):
    from toponav.io.logs import read_log

    good = [fl(RANGES, t=float(i)) for i in range(3)]
    bad = ["FLASER 180 1.0 x y"] * 10
    p = write(tmp_path, "mostly_bad.log", good + bad)
    with pytest.raises(MapFormatError, match="10 malformed lines: only 3 scans read, about 77 % of the log lost"):
        read_log(p)
    assert len(read_log(p, allow_partial=True)) == 3


def test_a_flip_that_decodes_to_garbage_counts_from_the_first_bad_line(tmp_path):
    from toponav.io.logs import ParseReport

    r = ParseReport("x.log.gz", "carmen", lines=1000, corrupt=True, damage_offset=990, file_bytes=1000)
    r.counts["FLASER"] = 60
    r.bad_line(61, "FLASER", "not a number")
    r.unknown["ODO3"] = 400
    assert r.lost_share() > 0.9  # the offset says 1 %, the lines after line 61 say otherwise
    assert "400 lines of unknown types (ODO3 400)" in r.summary() and "{" not in r.summary()
    clean = ParseReport("y.log", "carmen", lines=1000)
    clean.counts["FLASER"] = 999
    clean.bad_line(2, "FLASER", "short")
    assert clean.lost_share() < 0.01  # one bad line in an undamaged file loses one line
