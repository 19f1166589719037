"""The robot-log model every log reader produces.

A :class:`RobotLog` is a sequence of laser scans in the order the log holds
them, each with its time stamp, the odometry pose at that instant
(``T_odom_base``) and, where the log has one, a reference pose ``T_map_base``
(for the Radish "corrected" logs: the SLAM-aligned pose). The odometry stream
(``ODOM`` / ``O`` lines) is kept beside it.

Readers never stop at a bad line: every line is counted in a
:class:`ParseReport` by type; malformed lines (too short, non-numeric
fields), unknown message types and a truncated or corrupt gzip stream are
counted and the reading goes on. A log with no usable scan at all raises
:class:`~toponav.core.errors.MapFormatError`, naming the file; so does, in
:func:`read_log`, a log of which most was lost (a gzip stream corrupt early
on, most message lines malformed) unless ``allow_partial=True``.

A gzip stream that ends before its end-of-stream marker is *truncated* (the
file was cut); one whose deflate data or checksum does not decode is
*corrupt* (bytes were changed), and the report names the byte offset where
the damage starts.

Time stamps are kept as the log writes them. Several classic logs print
them with six significant digits (``1.13486e+09``) or not at all (``0``),
so they can repeat or run backwards; :attr:`ParseReport.nonmonotonic_times`
counts the steps that do not increase, and scans are never re-ordered by
time (the file order is the order the robot recorded them in).
"""

from __future__ import annotations

import gzip
import os
import zlib
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from toponav.core.errors import MapFormatError
from toponav.core.types import LaserScan, Observation

# Number of offending lines a report keeps verbatim (line number + reason).
MAX_EXAMPLES = 10
# Readings at or above this [m] are SICK error / no-return codes (8183..8191 cm).
SICK_NO_RETURN = 80.0
# Readings within this [m] of a log's largest reading belong to its no-return cluster.
NO_RETURN_BAND = 0.25
# A no-return cluster's most frequent value holds at least this share of all
# readings (else the largest readings are taken for real returns).
NO_RETURN_MIN_SHARE = 0.002
# No laser of the CARMEN era codes "no return" below this range [m].
NO_RETURN_MIN_RANGE = 10.0
_CHUNK = 1 << 20
_PIECE = 1 << 12


@dataclass
class ParseReport:
    """What a reader found in a log file.

    Attributes
    ----------
    path
        The file read.
    format
        ``"carmen"`` or ``"cmu"``.
    lines
        Lines read (blank lines included).
    counts
        Well-formed lines per message type (``"#"`` for comments, ``""`` for blank lines).
    malformed
        Malformed lines per message type.
    unknown
        Lines of message types the reader does not know, per type.
    ignored
        Lines of known message types the log model has no use for, per type.
    truncated
        True when a gzip stream ended before its end-of-stream marker (the file
        was cut); the lines before the cut were read.
    corrupt
        True when a gzip stream does not decode (changed bytes, a bad
        checksum); the lines before the damage were read.
    damage_offset
        Compressed byte offset where a corrupt stream stops decoding, or None.
    file_bytes
        Size of the file [bytes] (0 when unknown).
    expected_messages
        Messages a bag's index announces on the topics read (0 when unknown).
    first_bad_line
        Line number of the first malformed line, or None.
    nonmonotonic_times
        Consecutive scans whose time stamp does not increase.
    no_return_range
        Readings at or above this range [m] were taken as "no return".
    examples
        Up to :data:`MAX_EXAMPLES` ``(line number, reason)`` of malformed lines.
    notes
        Conventions the reader applied (beam angles, sensor offset, poses).
    """

    path: str
    format: str
    lines: int = 0
    counts: Counter = field(default_factory=Counter)
    malformed: Counter = field(default_factory=Counter)
    unknown: Counter = field(default_factory=Counter)
    ignored: Counter = field(default_factory=Counter)
    truncated: bool = False
    corrupt: bool = False
    damage_offset: int | None = None
    file_bytes: int = 0
    expected_messages: int = 0
    first_bad_line: int | None = None
    nonmonotonic_times: int = 0
    no_return_range: float | None = None
    examples: list[tuple[int, str]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def bad_line(self, line_no: int, kind: str, reason: str) -> None:
        """Count one malformed line of type ``kind``."""
        self.malformed[kind] += 1
        if self.first_bad_line is None:
            self.first_bad_line = line_no
        if len(self.examples) < MAX_EXAMPLES:
            self.examples.append((line_no, f"{kind or 'line'}: {reason}"))

    @property
    def n_malformed(self) -> int:
        return int(sum(self.malformed.values()))

    @property
    def n_unknown(self) -> int:
        return int(sum(self.unknown.values()))

    def to_dict(self) -> dict:
        """A JSON-ready summary."""
        return {
            "path": self.path,
            "format": self.format,
            "lines": self.lines,
            "counts": dict(sorted(self.counts.items())),
            "malformed": dict(sorted(self.malformed.items())),
            "unknown": dict(sorted(self.unknown.items())),
            "ignored": dict(sorted(self.ignored.items())),
            "truncated": self.truncated,
            "corrupt": self.corrupt,
            "damage_offset": self.damage_offset,
            "lost_share": self.lost_share(),
            "nonmonotonic_times": self.nonmonotonic_times,
            "no_return_range": self.no_return_range,
            "examples": [[n, r] for n, r in self.examples],
            "notes": list(self.notes),
        }

    def summary(self) -> str:
        """One line for a terminal."""
        parts = [f"{k or 'blank'} {v}" for k, v in sorted(self.counts.items())]
        unit = "messages" if self.format == "rosbag" else "lines"
        s = f"{Path(self.path).name}: {self.lines} {unit} ({', '.join(parts)})"
        if self.n_malformed:
            s += f"; {self.n_malformed} malformed"
        if self.n_unknown:
            top = self.unknown.most_common(5)
            more = len(self.unknown) - len(top)
            s += f"; {self.n_unknown} lines of unknown types (" + ", ".join(f"{k} {v}" for k, v in top)
            s += f", {more} more types)" if more else ")"
        if self.damage():
            s += f"; {self.damage()}"
        if self.nonmonotonic_times:
            s += f"; {self.nonmonotonic_times} non-increasing time stamps"
        return s

    def damage(self) -> str:
        """``"gzip stream corrupt at byte N of M"``, ``"gzip stream truncated"`` or ``""``."""
        if self.corrupt and self.format == "rosbag":
            return f"bag data corrupt after {self.lines} of {self.expected_messages or '?'} messages"
        if self.corrupt:
            where = f" at byte {self.damage_offset} of {self.file_bytes}" if self.damage_offset is not None else ""
            return f"gzip stream corrupt{where}"
        if self.truncated:
            return "gzip stream truncated"
        return ""

    def lost_share(self) -> float:
        """Estimated share of the log lost (0..1), the largest of: the compressed bytes after the
        damage of a corrupt stream (for a bag: the announced messages not read); the malformed
        share of the message lines (with the unknown types, in a corrupt stream); in a corrupt
        stream, the lines from the first malformed one on."""
        lost = 0.0
        if self.corrupt and self.damage_offset is not None and self.file_bytes > 0:
            lost = 1.0 - min(1.0, self.damage_offset / self.file_bytes)
        elif self.corrupt and self.expected_messages > 0:
            lost = 1.0 - min(1.0, self.lines / self.expected_messages)
        messages = sum(v for k, v in self.counts.items() if k not in ("#", "")) + self.n_malformed
        messages += self.n_unknown + int(sum(self.ignored.values()))
        if messages:
            # In a corrupt stream the "unknown types" are garbage too.
            bad = self.n_malformed + (self.n_unknown if self.corrupt else 0)
            lost = max(lost, bad / messages)
        if self.corrupt and self.first_bad_line is not None and self.lines:
            # A flipped bit can decode to garbage for a long way before the decoder notices:
            # everything from the first bad line on is suspect.
            lost = max(lost, 1.0 - min(1.0, (self.first_bad_line - 1) / self.lines))
        return float(lost)

    def check_complete(self, n_scans: int, *, allow_partial: bool = False, max_lost: float = 0.5) -> None:
        """Raise :class:`MapFormatError` when more than ``max_lost`` of the log was lost, unless ``allow_partial``."""
        lost = self.lost_share()
        if allow_partial or lost <= max_lost:
            return
        what = self.damage() or f"{self.n_malformed} malformed lines"
        raise MapFormatError(
            f"{self.path}: {what}: only {n_scans} scans read, about {100 * lost:.0f} % of the log lost;"
            " pass --allow-partial (allow_partial=True) to use what was read"
        )


@dataclass(frozen=True, eq=False)
class RobotLog:
    """Laser scans with their times, odometry and (optional) reference poses.

    Parameters
    ----------
    scans
        ``S`` scans in log order; ranges [m], beam angles [rad] in the laser
        frame, ``T_base_laser`` the sensor offset in ``base_link``.
    t
        ``(S,)`` time stamps [s] as the log writes them.
    odom
        ``(S, 3)`` odometry pose ``T_odom_base`` at each scan.
    reference
        ``(S, 3)`` reference pose ``T_map_base`` at each scan, or None when the
        log has none (raw logs).
    odom_t, odom_stream
        ``(M,)`` times [s] and ``(M, 3)`` poses ``T_odom_base`` of the
        odometry messages.
    params
        ``PARAM`` name -> value (CARMEN), the header fields (CMU) or the
        topics and frames used (bags).
    report
        What the reader found.
    raw_odometry
        True when ``odom`` is the robot's own odometry even though the log has
        reference poses (a bag with a ground-truth or localization topic):
        localization then runs on it and scores against the reference.
        False for the corrected CARMEN logs, whose odometry follows the
        corrected path.
    """

    scans: tuple[LaserScan, ...]
    t: np.ndarray
    odom: np.ndarray
    reference: np.ndarray | None
    odom_t: np.ndarray
    odom_stream: np.ndarray
    params: dict[str, str]
    report: ParseReport
    raw_odometry: bool = False

    def __post_init__(self) -> None:
        s = len(self.scans)
        t = np.asarray(self.t, dtype=np.float64).reshape(-1)
        odom = np.asarray(self.odom, dtype=np.float64).reshape(-1, 3)
        if t.shape != (s,) or odom.shape != (s, 3):
            raise ValueError(f"{s} scans need t (S,) and odom (S, 3), got {t.shape} and {odom.shape}")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "odom", odom)
        if self.reference is not None:
            ref = np.asarray(self.reference, dtype=np.float64).reshape(-1, 3)
            if ref.shape != (s, 3):
                raise ValueError(f"reference must be (S, 3) = ({s}, 3), got {ref.shape}")
            object.__setattr__(self, "reference", ref)
        object.__setattr__(self, "odom_t", np.asarray(self.odom_t, dtype=np.float64).reshape(-1))
        object.__setattr__(self, "odom_stream", np.asarray(self.odom_stream, dtype=np.float64).reshape(-1, 3))

    def __len__(self) -> int:
        return len(self.scans)

    @property
    def name(self) -> str:
        """File name without ``.gz`` and the log suffix."""
        n = Path(self.report.path).name
        for suffix in (".gz", ".log", ".clf", ".txt", ".bag", ".db3", ".mcap"):
            if n.endswith(suffix):
                n = n[: -len(suffix)]
        return n

    @property
    def has_reference(self) -> bool:
        return self.reference is not None

    @property
    def duration(self) -> float:
        """Time [s] between the first and the last scan (0 for fewer than two)."""
        return float(self.t[-1] - self.t[0]) if len(self) > 1 else 0.0

    def head(self, n: int) -> RobotLog:
        """The first ``n`` scans (an excerpt, e.g. for tests); the odometry stream up to the last one."""
        return self.subset(0, n)

    def subset(self, start: int, stop: int | None = None) -> RobotLog:
        """Scans ``start:stop`` and the odometry messages between the first and the last of them."""
        n = len(self)
        start = min(max(0, int(start)), n)
        stop = n if stop is None else min(max(start, int(stop)), n)
        if start == 0 and stop == n:
            return self
        t0 = self.t[start] if start < stop and start > 0 else -np.inf
        t1 = self.t[stop - 1] if stop > start else -np.inf
        keep = (self.odom_t >= t0) & (self.odom_t <= t1)
        return replace(
            self,
            scans=self.scans[start:stop],
            t=self.t[start:stop],
            odom=self.odom[start:stop],
            reference=None if self.reference is None else self.reference[start:stop],
            odom_t=self.odom_t[keep],
            odom_stream=self.odom_stream[keep],
        )

    def with_reference_from(self, other: RobotLog, tol: float = 1e-3) -> RobotLog:
        """This log with ``other``'s reference poses attached where the time stamps agree.

        Scans of ``other`` whose time stamp is within ``tol`` [s] of one of
        this log's give that scan its reference pose; the other scans get NaN.
        This is how a raw log is scored against a corrected log of the same run
        (``mit-csail.clf`` holds every scan of the corrected ``csail.log``).

        Raises
        ------
        MapFormatError
            ``other`` has no reference poses, or no time stamp matches.
        """
        if other.reference is None:
            raise MapFormatError(f"{other.report.path}: has no reference poses to attach")
        ref = np.full((len(self), 3), np.nan)
        order = np.argsort(self.t, kind="stable")
        ts = self.t[order]
        pos = np.clip(np.searchsorted(ts, other.t), 1, max(len(ts) - 1, 1))
        matched = 0
        for j, (p, tj) in enumerate(zip(pos, other.t)):
            cands = [c for c in (p - 1, p) if 0 <= c < len(ts)]
            c = min(cands, key=lambda c: abs(ts[c] - tj))
            if abs(ts[c] - tj) <= tol:
                ref[order[c]] = other.reference[j]
                matched += 1
        if matched == 0:
            raise MapFormatError(f"{other.report.path}: no time stamp matches {self.report.path} within {tol} s")
        report = replace(self.report, notes=[*self.report.notes,
                         f"reference poses of {matched} scans from {Path(other.report.path).name}"])  # fmt: skip
        return replace(self, reference=ref, report=report)

    def observations(self) -> Iterator[Observation]:
        """The scans as :class:`~toponav.core.types.Observation` (``odom`` = ``T_odom_base``)."""
        for i, scan in enumerate(self.scans):
            yield Observation(t=float(self.t[i]), odom=self.odom[i].copy(), scan=scan)

    def beam_counts(self) -> np.ndarray:
        """``(S,)`` number of beams of each scan."""
        return np.array([s.ranges.size for s in self.scans], dtype=np.int64)


# -- shared reader helpers -----------------------------------------------------------


def iter_text_lines(path: Path, report: ParseReport) -> Iterator[str]:
    """Lines of a plain or gzip-compressed text file, decoded leniently.

    A gzip stream that ends early sets ``report.truncated``, one that does not
    decode sets ``report.corrupt`` (and ``report.damage_offset``); either ends
    the iteration after the last complete line; the partial line after
    it is counted as malformed (type ``"partial"``) and not yielded.
    Concatenated gzip members are read one after another.
    """
    try:
        fh = open(path, "rb")  # noqa: SIM115 - closed below, generator-owned
    except OSError as err:
        raise MapFormatError(f"{path}: cannot open log: {err.strerror or err}") from err
    with fh:
        try:
            report.file_bytes = os.fstat(fh.fileno()).st_size
        except OSError:
            report.file_bytes = 0
        magic = fh.read(2)
        fh.seek(0)
        if magic == b"\x1f\x8b":
            chunks = _gunzip_chunks(fh, report)
        else:
            chunks = iter(lambda: fh.read(_CHUNK), b"")
        pending = b""
        for chunk in chunks:
            pending += chunk
            *complete, pending = pending.split(b"\n")
            for raw in complete:
                yield raw.decode("utf-8", errors="replace").rstrip("\r")
        if pending:
            if report.truncated or report.corrupt:
                # A line cut by the damage can still look complete (a time stamp cut short).
                report.lines += 1
                report.bad_line(report.lines, "partial", f"last line before the damage ({report.damage()}), dropped")
            else:
                yield pending.decode("utf-8", errors="replace").rstrip("\r")


def _gunzip_chunks(fh, report: ParseReport) -> Iterator[bytes]:
    d = zlib.decompressobj(wbits=31)
    fed = False  # the current member has received input
    offset = 0  # compressed bytes handed to the decompressor so far
    while True:
        data = fh.read(_CHUNK)
        if not data:
            if fed and not d.eof:
                report.truncated = True
                report.notes.append("gzip stream ends before its end-of-stream marker")
                tail = d.flush()
                if tail:
                    yield tail
            return
        data = memoryview(data)
        while data:
            fed = True
            # Small pieces: on damage, everything before the bad piece is kept.
            piece, data = data[:_PIECE], data[_PIECE:]
            try:
                out = d.decompress(piece)
            except zlib.error as err:
                report.corrupt = True
                report.damage_offset = offset
                report.notes.append(
                    f"gzip stream is corrupt from about byte {offset} of {report.file_bytes} ({err});"
                    " read up to the damage"
                )
                return
            offset += len(piece) - len(d.unused_data)
            if out:
                yield out
            if not d.eof:
                continue
            data = memoryview(d.unused_data + bytes(data))
            d = zlib.decompressobj(wbits=31)
            fed = False
            if data and not b"\x1f\x8b".startswith(bytes(data[:2])):
                report.notes.append("trailing bytes after the gzip stream ignored")
                return


def open_maybe_gzip(path: Path):
    """A text handle on a plain or gzip file (for small, trusted files such as maps)."""
    with open(path, "rb") as fh:
        gz = fh.read(2) == b"\x1f\x8b"
    return gzip.open(path, "rt", errors="replace") if gz else open(path, errors="replace")  # noqa: SIM115


def parse_floats(tokens: list[str]) -> np.ndarray | None:
    """Tokens as float64, or None when one of them is not a finite-or-inf number."""
    try:
        a = np.array(tokens, dtype=np.float64)
    except ValueError:
        return None
    if np.isnan(a).any():
        return None
    return a


def detect_no_return(ranges: list[np.ndarray], explicit: float | None = None) -> float | None:
    """The range [m] from which readings mean "no return", or None.

    ``explicit`` wins when given. Otherwise readings at or above
    :data:`SICK_NO_RETURN` (the SICK error codes 81.83 .. 81.91 m) are no
    return. Failing that, a *cluster* at the top of the range is: within
    :data:`NO_RETURN_BAND` of the largest reading (at least
    :data:`NO_RETURN_MIN_RANGE`), one value repeats far more often than the
    others (five times their median count, at least
    :data:`NO_RETURN_MIN_SHARE` of all readings, at most half of them): the
    50 m / 51.16 m codes of some Radish logs. Then every reading within the
    band is a no return.
    """
    if explicit is not None:
        return float(explicit)
    if not ranges:
        return None
    r = np.concatenate([np.asarray(x, dtype=np.float64).ravel() for x in ranges])
    r = r[np.isfinite(r)]
    if r.size == 0:
        return None
    if (r >= SICK_NO_RETURN).any():
        return SICK_NO_RETURN
    top = float(r.max())
    if top < NO_RETURN_MIN_RANGE:
        return None
    lo = top - NO_RETURN_BAND
    _, counts = np.unique(np.round(r[r >= lo], 3), return_counts=True)
    i = int(np.argmax(counts))
    mode = int(counts[i])
    others = np.delete(counts, i)
    typical = float(np.median(others)) if others.size else 1.0
    if mode >= max(3.0, NO_RETURN_MIN_SHARE * r.size) and mode <= 0.5 * r.size and mode >= 5.0 * typical:
        return lo
    return None


def make_scans(
    ranges: list[np.ndarray],
    angles: list[np.ndarray],
    T_base_laser: np.ndarray,
    no_return: float | None,
    range_min: float,
    range_max_hint: list[float] | None = None,
) -> tuple[LaserScan, ...]:
    """LaserScans with every no-return reading set to exactly ``range_max``.

    ``range_max`` is ``no_return`` when known; else the scan's own
    ``range_max_hint`` (a header value), else just above its largest reading,
    so that every reading counts as a return.
    """
    out = []
    T = np.asarray(T_base_laser, dtype=np.float64)
    for i, (r, a) in enumerate(zip(ranges, angles)):
        r = np.asarray(r, dtype=np.float64)
        if no_return is not None:
            rmax = float(no_return)
        elif range_max_hint is not None and range_max_hint[i] > 0 and np.isfinite(range_max_hint[i]):
            rmax = float(range_max_hint[i])
        else:
            finite = r[np.isfinite(r)]
            rmax = float(np.nextafter(finite.max(), np.inf)) if finite.size else 1.0
        r = r.copy()
        r[r >= rmax] = rmax
        r[r < 0.0] = np.nan
        r.setflags(write=False)
        a = np.asarray(a, dtype=np.float64)
        a.setflags(write=False)
        out.append(LaserScan(ranges=r, angles=a, range_min=range_min, range_max=rmax, T_base_laser=T))
    return tuple(out)


def count_nonmonotonic(t: np.ndarray) -> int:
    """Steps of ``t`` that do not increase."""
    return int(np.count_nonzero(np.diff(np.asarray(t, dtype=np.float64)) <= 0.0)) if len(t) > 1 else 0


def read_log(path: str | Path, *, allow_partial: bool = False, **kwargs) -> RobotLog:
    """Read a CARMEN or CMU Wean Hall log or a ROS bag, telling them apart.

    A ``.bag``, ``.db3`` or ``.mcap`` file, or a folder with a
    ``metadata.yaml``, is a bag (:func:`toponav.io.rosbag.read_bag`); a text
    log is CMU when its first message is an ``L`` or ``O`` line, else
    CARMEN. Keyword arguments go to the reader.

    A log of which more than half was lost (see :meth:`ParseReport.lost_share`)
    raises :class:`MapFormatError` unless ``allow_partial``.
    """
    path = Path(path)
    from toponav.io.rosbag import is_bag

    if is_bag(path):
        from toponav.io.rosbag import read_bag

        log = read_bag(path, **kwargs)
    elif sniff_log_format(path) == "cmu":
        from toponav.io.cmu import read_cmu_log

        log = read_cmu_log(path, **kwargs)
    else:
        from toponav.io.carmen import read_carmen

        log = read_carmen(path, **kwargs)
    if kwargs.get("max_scans") is None:  # an excerpt reads only the start: nothing to judge
        log.report.check_complete(len(log), allow_partial=allow_partial)
    return log


def sniff_log_format(path: Path) -> str:
    """``"cmu"`` when the first message is an ``L`` or ``O`` line, else ``"carmen"``."""
    probe = ParseReport(str(path), "?")
    lines = iter_text_lines(path, probe)
    try:
        for i, line in enumerate(lines):
            tok = line.split(maxsplit=1)
            if tok and not tok[0].startswith("#"):
                return "cmu" if tok[0] in ("L", "O") else "carmen"
            if i > 1000:
                break
    finally:
        lines.close()
    return "carmen"
