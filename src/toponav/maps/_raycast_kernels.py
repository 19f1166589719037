"""Numba kernels for exact grid raycasting.

Everything here works in the grid's own frame and in cell units: ``x`` runs
along columns, ``y`` along rows, cell ``[r, c]`` covers ``[c, c+1) x [r, r+1)``.
Cells are half-open, like ``floor``: a ray running exactly along a cell
boundary lies in the cell above / to the right of it, and a ray through a cell
corner goes straight to the diagonal neighbour. Outside the grid nothing is
solid. The public wrapper is :mod:`toponav.maps.raycast`.

Two traversals give the same ranges (to rounding, ties at corners resolved by
the same rule):

- :func:`cast_one`, the Amanatides & Woo cell-by-cell traversal on the
  ``uint8`` mask: the reference;
- :func:`cast_one_lines`, used by the batch kernels: the same cells, one grid
  line at a time. A ray whose major axis is ``u`` (``|du| >= |dv|``) meets
  each line ``v = const`` in a run of consecutive cells along ``u``; the run's
  end follows from where the ray crosses the next line, kept in 24.40 fixed
  point (one integer add per line), and the run is tested against the line's
  bit-packed cells (:func:`pack_lines`) with one 64-bit window and a
  trailing/leading-zero count. Rays along ``x`` use the rows' bits, rays along
  ``y`` the columns' (the transposed mask), so every run is contiguous in
  memory. Each table also has its bands (:func:`pack_bands`, the OR of 8
  lines): the cells a ray visits in the rest of a band lie in one run of the
  band's line, so an empty band skips 8 lines at once. All of it
  (:func:`build_tables`) takes about 30 % of the ``uint8`` mask's memory.
"""

from __future__ import annotations

import math

import numpy as np
from numba import intp, njit, prange, uint64, uintp
from numba.cpython.unsafe.numbers import leading_zeros, trailing_zeros
from numba.extending import intrinsic

# Finite stand-in for "never crosses": fastmath-safe, unlike inf.
_FAR = 1.0e300


@njit(cache=True, inline="always")
def dda_axis(p0, d, i):
    """One axis of the Amanatides-Woo traversal: ``(step, t_max, t_delta)``.

    ``p0`` is the start coordinate in cells, ``d`` the direction component and
    ``i`` the start cell; ``t_max`` is the ray parameter of the first boundary
    crossing on this axis and ``t_delta`` that between crossings (``_FAR`` on an
    axis the ray does not move along).
    """
    if d > 0.0:
        return 1, (i + 1 - p0) / d, 1.0 / d
    if d < 0.0:
        return -1, (i - p0) / d, -1.0 / d
    return 0, _FAR, _FAR


# Crossings closer than this [cells] count as one (a ray through a cell corner).
_TIE = 1.0e-9
# nsz/arcp/contract only: no nnan/ninf, so the NaN guard below stays valid.
_FASTMATH = {"nsz", "arcp", "contract"}


@njit(cache=True, fastmath=_FASTMATH, nogil=True, inline="always")
def _grid_entry(rows, cols, x0, y0, dx, dy, max_t):
    """Where a ray enters the grid box ``[0, cols] x [0, rows]`` (slab method).

    Returns ``(t_in, ix, iy, inv_x, inv_y)``: the entry parameter (0 when the
    origin is inside, -1 when the ray misses the box within ``max_t``), the
    entry cell and ``1 / dx``, ``1 / dy`` (0 on an axis the ray does not move
    along).
    """
    w = float(cols)
    h = float(rows)
    t_in = 0.0
    t_out = max_t
    inv_x = 0.0
    inv_y = 0.0
    if dx != 0.0:
        inv_x = 1.0 / dx
        ta = (0.0 - x0) * inv_x
        tb = (w - x0) * inv_x
        if ta > tb:
            ta, tb = tb, ta
        t_in = max(t_in, ta)
        t_out = min(t_out, tb)
    elif x0 < 0.0 or x0 >= w:
        return -1.0, 0, 0, inv_x, inv_y
    if dy != 0.0:
        inv_y = 1.0 / dy
        ta = (0.0 - y0) * inv_y
        tb = (h - y0) * inv_y
        if ta > tb:
            ta, tb = tb, ta
        t_in = max(t_in, ta)
        t_out = min(t_out, tb)
    elif y0 < 0.0 or y0 >= h:
        return -1.0, 0, 0, inv_x, inv_y
    if t_in > t_out:
        return -1.0, 0, 0, inv_x, inv_y
    if t_in > 0.0:
        ix = int(math.floor(x0 + t_in * dx))
        iy = int(math.floor(y0 + t_in * dy))
    else:
        ix = int(math.floor(x0))
        iy = int(math.floor(y0))
    # Round-off at the box entry may land one cell outside.
    ix = min(max(ix, 0), cols - 1)
    iy = min(max(iy, 0), rows - 1)
    return t_in, ix, iy, inv_x, inv_y


@njit(cache=True, fastmath=_FASTMATH, nogil=True)
def cast_one(solid, x0, y0, dx, dy, max_t):
    """Distance [cells] from ``(x0, y0)`` along unit ``(dx, dy)`` to the first solid cell.

    The cell-by-cell reference traversal. Returns ``max_t`` when nothing solid
    lies within ``max_t`` cells (or the ray leaves the grid first), ``0`` when
    the origin is in a solid cell and NaN for a non-finite input.
    """
    if not (math.isfinite(x0) and math.isfinite(y0) and math.isfinite(dx) and math.isfinite(dy)):
        return np.nan
    rows, cols = solid.shape
    t_in, ix, iy, _, _ = _grid_entry(rows, cols, x0, y0, dx, dy, max_t)
    if t_in < 0.0:
        return max_t

    # Next boundary crossings, measured from the true origin so that
    # entering from outside does not shift the lattice.
    step_x, t_max_x, t_dx = dda_axis(x0, dx, ix)
    step_y, t_max_y, t_dy = dda_axis(y0, dy, iy)

    t = t_in
    while True:
        if solid[iy, ix]:
            return t
        # max(t, .): a crossing before the entry (a ray along a cell boundary that
        # enters the grid from outside) must not move t back.
        if t_max_x < t_max_y - _TIE:
            t = max(t, t_max_x)
            ix += step_x
            t_max_x += t_dx
            if t > max_t or ix < 0 or ix >= cols:
                return max_t
        elif t_max_y < t_max_x - _TIE:
            t = max(t, t_max_y)
            iy += step_y
            t_max_y += t_dy
            if t > max_t or iy < 0 or iy >= rows:
                return max_t
        else:  # through a corner: straight to the diagonal neighbour
            t = max(t, t_max_x, t_max_y)
            ix += step_x
            iy += step_y
            t_max_x += t_dx
            t_max_y += t_dy
            if t > max_t or ix < 0 or ix >= cols or iy < 0 or iy >= rows:
                return max_t


# -- line-by-line traversal on bit-packed lines -------------------------------------------

BAND = 8
"""Lines per band in :func:`pack_bands`."""
LINE_PAD = 64
"""Zero bits before a line's first cell in :func:`pack_lines` (and at least as many after)."""
_FRAC = 40
_ONE = float(1 << _FRAC)
# _TIE in fixed point: a line crossing this close to a cell corner passes through it.
_TIE_FX = int(_TIE * (1 << _FRAC))
_ALL = np.uint64(0xFFFFFFFFFFFFFFFF)


def _words(n):
    """Words per line in :func:`pack_lines` for lines of ``n`` cells: the cells, then 64 to 127 zero bits."""
    return (n + 63) // 64 + 2


line_words = njit(cache=True, inline="always")(_words)
"""Compiled :func:`_words`, for the kernels."""


def pack_lines(solid: np.ndarray) -> np.ndarray:
    """Bit-pack the lines (rows) of a ``(n_lines, n)`` mask.

    Returns the lines one after the other, ``line_words(n)`` words each, as a
    flat ``uint64`` array: bit ``LINE_PAD + i`` (little-endian, word ``j`` of a
    line holding its bits ``64 j`` to ``64 j + 63``) of line ``k`` is
    ``solid[k, i] != 0``; every other bit is 0.
    """
    n_lines, n = solid.shape
    words = _words(n)
    bits = np.zeros((n_lines, words * 64), dtype=bool)
    bits[:, LINE_PAD : LINE_PAD + n] = solid != 0
    packed = np.packbits(bits, axis=1, bitorder="little")
    return np.ascontiguousarray(packed.view("<u8").astype(np.uint64, copy=False).reshape(-1))


def pack_bands(lines: np.ndarray, n_lines: int, n: int) -> np.ndarray:
    """OR of each :data:`BAND` consecutive lines of :func:`pack_lines` output (same layout, one line per band)."""
    words = _words(n)
    n_bands = -(-n_lines // BAND)
    padded = np.zeros((n_bands * BAND, words), dtype=np.uint64)
    padded[:n_lines] = lines.reshape(n_lines, words)
    return np.ascontiguousarray(np.bitwise_or.reduce(padded.reshape(n_bands, BAND, words), axis=1).reshape(-1))


def build_tables(solid: np.ndarray) -> tuple[np.ndarray, tuple[int, int, int, int]]:
    """The line tables of a ``(rows, cols)`` solid mask, in one flat ``uint64`` array.

    Returns ``(tab, offs)``: ``tab`` holds, one after the other, the bit-packed
    rows, the bit-packed columns (:func:`pack_lines` of the mask and of its
    transpose) and their bands (:func:`pack_bands`); ``offs`` gives the word
    where each of the four starts.
    """
    rows, cols = solid.shape
    row_lines = pack_lines(solid)
    col_lines = pack_lines(solid.T)
    parts = (row_lines, col_lines, pack_bands(row_lines, rows, cols), pack_bands(col_lines, cols, rows))
    starts = np.cumsum([0] + [p.size for p in parts[:-1]])
    return np.ascontiguousarray(np.concatenate(parts)), tuple(int(o) for o in starts)


@njit(cache=True, inline="always")
def _window(flat, base, p):
    """Bits ``p`` to ``p + 63`` of the line starting at word ``base`` of ``flat``, as one word (bit ``p`` lowest)."""
    w = base + (p >> 6)
    s = uint64(p & 63)
    lo = flat[uintp(w)] >> s
    hi = (flat[uintp(w + 1)] << uint64(1)) << (uint64(63) - s)
    return lo | hi


@njit(cache=True, inline="always")
def _first_up(flat, base, a, b):
    """Smallest solid cell index in ``[a, b]`` (``a <= b``) of the line at ``base``, or -1."""
    while True:
        n = b - a
        w = _window(flat, base, a + LINE_PAD) & (_ALL >> uint64(63 - min(n, 63)))
        if w != uint64(0):
            return a + intp(trailing_zeros(w))
        if n < 64:
            return -1
        a += 64


@njit(cache=True, inline="always")
def _first_down(flat, base, a, b):
    """Largest solid cell index in ``[b, a]`` (``b <= a``) of the line at ``base``, or -1."""
    while True:
        n = a - b
        w = _window(flat, base, a + LINE_PAD - 63) & (_ALL << uint64(63 - min(n, 63)))
        if w != uint64(0):
            return a - intp(leading_zeros(w))
        if n < 64:
            return -1
        a -= 64


# The two marches share their arguments: the ray is at cell ``iu`` of line ``iv``
# (whose words start at ``tab[lines0 + iv * stride]``, its band's at
# ``tab[bands0 + (iv // BAND) * stride]``) with entry parameter ``t_in``; ``U`` is
# the fixed-point ``u`` where it crosses into the next line, ``K`` the change of
# ``U`` per line, ``sv`` the line step; ``iv_cut`` is the line it is in at ``max_t``
# (where the run ends at ``u_lim``, the cell of ``u`` at ``max_t`` clamped to the
# grid) and ``iv_end`` the last line it visits in the grid. A hit in a line's first
# cell is where the ray entered the line: ``t_in`` on the first line,
# ``(iv - off) * inv_dv`` after.


@njit(cache=True, fastmath=_FASTMATH, nogil=True, inline="always")
def _band_lines(iv, sv, iv_end):
    """Lines from ``iv`` to the end of its band (or to ``iv_end``) in the direction ``sv``."""
    if sv > 0:
        return min(BAND - (iv & (BAND - 1)), iv_end - iv + 1)
    if sv < 0:
        return min((iv & (BAND - 1)) + 1, iv - iv_end + 1)
    return 1


@njit(cache=True, fastmath=_FASTMATH, nogil=True, inline="always")
def _march_up(
    tab, lines0, bands0, stride, u0, off, inv_du, inv_dv, t_in, max_t, iu, iv, U, K, sv, iv_cut, iv_end, u_lim
):
    """Line march for ``du > 0``."""
    first = True
    while True:
        m = _band_lines(iv, sv, iv_end)
        if m > 1:
            # The ray's cells in the rest of this band lie in columns [iu, last] of its lines.
            U_band = U + K * (m - 1)
            if 0 <= (iv_cut - iv) * sv < m:
                last = u_lim
            else:
                last = min((U_band - _TIE_FX - 1) >> _FRAC, u_lim)
            if _first_up(tab, bands0 + (iv // BAND) * stride, iu, max(last, iu)) < 0:
                iv += sv * (m - 1)
                if iv == iv_end:
                    return max_t
                nxt = max((U_band + _TIE_FX) >> _FRAC, iu)
                if nxt > u_lim:
                    return max_t
                iv += sv
                first = False
                iu = nxt
                U = U_band + K
                continue
        base = lines0 + iv * stride
        for _ in range(m):
            if iv == iv_cut:
                last = u_lim
            else:
                last = min((U - _TIE_FX - 1) >> _FRAC, u_lim)
            h = _first_up(tab, base, iu, max(last, iu))
            if h >= 0:
                if h != iu:
                    t = (h - u0) * inv_du
                elif first:
                    t = t_in
                else:
                    t = (iv - off) * inv_dv
                return min(t, max_t)
            if iv == iv_end:
                return max_t
            nxt = max((U + _TIE_FX) >> _FRAC, iu)
            if nxt > u_lim:
                return max_t
            iv += sv
            base += sv * stride
            first = False
            iu = nxt
            U += K


@njit(cache=True, fastmath=_FASTMATH, nogil=True, inline="always")
def _march_down(
    tab, lines0, bands0, stride, u0, off, inv_du, inv_dv, t_in, max_t, iu, iv, U, K, sv, iv_cut, iv_end, u_lim
):
    """Line march for ``du < 0``."""
    first = True
    while True:
        m = _band_lines(iv, sv, iv_end)
        if m > 1:
            U_band = U + K * (m - 1)
            if 0 <= (iv_cut - iv) * sv < m:
                last = u_lim
            else:
                last = max((U_band + _TIE_FX) >> _FRAC, u_lim)
            if _first_down(tab, bands0 + (iv // BAND) * stride, iu, min(last, iu)) < 0:
                iv += sv * (m - 1)
                if iv == iv_end:
                    return max_t
                nxt = min((U_band - _TIE_FX - 1) >> _FRAC, iu)
                if nxt < u_lim:
                    return max_t
                iv += sv
                first = False
                iu = nxt
                U = U_band + K
                continue
        base = lines0 + iv * stride
        for _ in range(m):
            if iv == iv_cut:
                last = u_lim
            else:
                last = max((U + _TIE_FX) >> _FRAC, u_lim)
            h = _first_down(tab, base, iu, min(last, iu))
            if h >= 0:
                if h != iu:
                    t = (h + 1 - u0) * inv_du
                elif first:
                    t = t_in
                else:
                    t = (iv - off) * inv_dv
                return min(t, max_t)
            if iv == iv_end:
                return max_t
            nxt = min((U - _TIE_FX - 1) >> _FRAC, iu)
            if nxt < u_lim:
                return max_t
            iv += sv
            base += sv * stride
            first = False
            iu = nxt
            U += K


@njit(cache=True, fastmath=_FASTMATH, nogil=True, inline="always")
def _march(tab, lines0, bands0, nu, nv, u0, v0, du, dv, inv_du, inv_dv, t_in, max_t, iu, iv):
    """Set up and run the line march along major axis ``u`` (``|du| >= |dv|``, ``du != 0``)."""
    lim = float(nu + 2)
    if dv != 0.0:
        if dv > 0.0:
            sv = 1
            vb = iv + 1
            off = v0
            iv_end = nv - 1
        else:
            sv = -1
            vb = iv
            off = v0 - 1.0
            iv_end = 0
        # Lines entered within max_t, counted in t as the cell traversal does, so a
        # ray along a line boundary with a tiny dv still changes line where it should.
        t_v = (vb - v0) * inv_dv
        n_cross = 0 if t_v > max_t else 1 + int(math.floor((max_t - t_v) * abs(dv)))
        iv_cut = iv + sv * n_cross
        iv_end = min(iv_end, iv_cut) if sv > 0 else max(iv_end, iv_cut)
        # Clamped to just outside the grid: beyond it the march stops anyway.
        ux = min(max(u0 + (vb - v0) * (du * inv_dv), -2.0), lim)
        k = min(max(du * abs(inv_dv), -lim), lim)
        U = intp(math.floor(ux * _ONE))
        K = intp(math.floor(k * _ONE + 0.5))
    else:
        sv = 0
        off = 0.0
        iv_end = iv
        iv_cut = iv
        U = intp(lim * _ONE)
        K = 0
    u_far = u0 + max_t * du
    stride = line_words(nu)
    if du > 0.0:
        u_lim = min(nu - 1, int(math.floor(u_far)))
        return _march_up(
            tab, lines0, bands0, stride, u0, off, inv_du, inv_dv, t_in, max_t, iu, iv, U, K, sv, iv_cut, iv_end, u_lim
        )
    u_lim = max(0, int(math.floor(u_far)))
    return _march_down(
        tab, lines0, bands0, stride, u0, off, inv_du, inv_dv, t_in, max_t, iu, iv, U, K, sv, iv_cut, iv_end, u_lim
    )


@njit(cache=True, fastmath=_FASTMATH, nogil=True)
def cast_one_lines(tab, offs, rows, cols, x0, y0, dx, dy, max_t):
    """:func:`cast_one` by line runs on bit-packed lines.

    ``tab``, ``offs``: :func:`build_tables` of the ``(rows, cols)`` solid
    mask. Same arguments otherwise, same result and conventions as
    :func:`cast_one`.
    """
    if not (math.isfinite(x0) and math.isfinite(y0) and math.isfinite(dx) and math.isfinite(dy)):
        return np.nan
    if 0.0 <= x0 < cols and 0.0 <= y0 < rows:  # the usual case: no entry to find
        t_in = 0.0
        ix = int(x0)
        iy = int(y0)
        inv_x = 1.0 / dx if dx != 0.0 else 0.0
        inv_y = 1.0 / dy if dy != 0.0 else 0.0
    else:
        t_in, ix, iy, inv_x, inv_y = _grid_entry(rows, cols, x0, y0, dx, dy, max_t)
        if t_in < 0.0:
            return max_t
    if dx == 0.0 and dy == 0.0:  # no direction: only the origin's cell
        p = ix + LINE_PAD
        word = tab[offs[0] + iy * line_words(cols) + (p >> 6)]
        return t_in if (word >> uint64(p & 63)) & uint64(1) else max_t
    # Rays mostly along x run through rows (u = x), the others through columns (u = y);
    # chosen by selects, not branches, since neighbouring rays often differ.
    xm = abs(dx) >= abs(dy)
    return _march(
        tab,
        offs[0] if xm else offs[1],
        offs[2] if xm else offs[3],
        cols if xm else rows,
        rows if xm else cols,
        x0 if xm else y0,
        y0 if xm else x0,
        dx if xm else dy,
        dy if xm else dx,
        inv_x if xm else inv_y,
        inv_y if xm else inv_x,
        t_in,
        max_t,
        ix if xm else iy,
        iy if xm else ix,
    )


@intrinsic
def _borrowed(typingctx, arr):
    """A view of ``arr`` without its reference count (NULL meminfo), valid while ``arr`` lives.

    Passing it to :func:`cast_one_lines` once per ray skips the atomic
    reference-count updates a refcounted array argument costs on every call.
    """

    def codegen(context, builder, sig, args):
        src = context.make_array(sig.args[0])(context, builder, args[0])
        dst = context.make_array(sig.return_type)(context, builder)
        context.populate_array(
            dst, data=src.data, shape=src.shape, strides=src.strides, itemsize=src.itemsize, meminfo=None
        )
        return dst._getvalue()

    return arr(arr), codegen


# -- batch kernels, map frame in and out ---------------------------------------------------
# ``frame`` = (x, y, cos yaw, sin yaw, yaw, resolution, 1 / resolution) of the grid
# origin; the tables come from :func:`build_tables` of the ``(rows, cols)`` mask.


@njit(cache=True, fastmath=_FASTMATH, nogil=True, inline="always")
def _to_grid(frame, px, py):
    """Map-frame point [m] -> grid-frame ``(x, y)`` [cells]."""
    dx = px - frame[0]
    dy = py - frame[1]
    return (frame[2] * dx + frame[3] * dy) * frame[6], (frame[2] * dy - frame[3] * dx) * frame[6]


@njit(cache=True, fastmath=_FASTMATH, nogil=True, inline="always")
def _to_range(t, max_t, frame, max_range):
    """Range [cells] -> [m]; exactly ``max_range`` for a ray without a hit."""
    return max_range if t >= max_t else t * frame[5]


# sin and cos of the headings, several rays at once: Cody-Waite reduction by pi/2 and the
# fdlibm kernel polynomials, within 1 ulp of math.sin / math.cos for |a| <= _SINCOS_MAX
# (math.sin / math.cos beyond, and for NaN); branch-free, so the loop vectorises.
_TWO_OVER_PI = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e00  # pi/2 in three parts, the first two of 33 bits
_PIO2_2 = 6.07710050630396597660e-11
_PIO2_3 = 2.02226624879595063154e-21
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
_SINCOS_MAX = 1.0e5
_RAY_BLOCK = 256


@njit(cache=True, fastmath=_FASTMATH, nogil=True, inline="always")
def _sincos(a):
    """``(cos a, sin a)`` for ``|a| <= _SINCOS_MAX``."""
    qf = math.floor(a * _TWO_OVER_PI + 0.5)
    r = ((a - qf * _PIO2_1) - qf * _PIO2_2) - qf * _PIO2_3
    z = r * r
    s = r + r * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    c = 1.0 - 0.5 * z + z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    q = int(qf)
    swap = (q & 1) != 0
    cq = s if swap else c
    sq = c if swap else s
    cq = -cq if ((q + 1) & 2) != 0 else cq
    sq = -sq if (q & 2) != 0 else sq
    return cq, sq


@njit(cache=True, fastmath=_FASTMATH, nogil=True, inline="always")
def _cast_block(view, offs, rows, cols, frame, origins, theta, max_range, max_t, out, i0, i1, cb, sb):
    """Rays ``i0`` to ``i1 - 1`` (at most ``_RAY_BLOCK``), with ``cb``, ``sb`` as scratch."""
    n = i1 - i0
    for k in range(n):
        cb[k], sb[k] = _sincos(theta[i0 + k] - frame[4])
    for k in range(n):
        i = i0 + k
        x, y = _to_grid(frame, origins[i, 0], origins[i, 1])
        c = cb[k]
        s = sb[k]
        a = theta[i] - frame[4]
        if not abs(a) <= _SINCOS_MAX:
            c = math.cos(a)
            s = math.sin(a)
        t = cast_one_lines(view, offs, rows, cols, x, y, c, s, max_t)
        out[i] = _to_range(t, max_t, frame, max_range)


@njit(cache=True, fastmath=_FASTMATH, nogil=True)
def cast_rays_serial(tab, offs, rows, cols, frame, origins, theta, max_range, out):
    """Ranges ``out[i]`` [m] of rays from ``origins[i]`` [m] along ``theta[i]`` [rad], map frame.

    ``tab``, ``offs``: :func:`build_tables` of the ``(rows, cols)`` solid mask;
    ``frame``: the grid origin (see above).
    """
    max_t = max_range * frame[6]
    view = _borrowed(tab)
    n = theta.shape[0]
    cb = np.empty(_RAY_BLOCK)
    sb = np.empty(_RAY_BLOCK)
    for i0 in range(0, n, _RAY_BLOCK):
        _cast_block(
            view, offs, rows, cols, frame, origins, theta, max_range, max_t, out, i0, min(i0 + _RAY_BLOCK, n), cb, sb
        )


@njit(cache=True, fastmath=_FASTMATH, parallel=True, nogil=True)
def cast_rays_parallel(tab, offs, rows, cols, frame, origins, theta, max_range, out):
    """Threaded :func:`cast_rays_serial` (same results)."""
    max_t = max_range * frame[6]
    view = _borrowed(tab)
    n = theta.shape[0]
    for j in prange((n + _RAY_BLOCK - 1) // _RAY_BLOCK):
        i0 = j * _RAY_BLOCK
        cb = np.empty(_RAY_BLOCK)
        sb = np.empty(_RAY_BLOCK)
        _cast_block(
            view, offs, rows, cols, frame, origins, theta, max_range, max_t, out, i0, min(i0 + _RAY_BLOCK, n), cb, sb
        )


@njit(cache=True, fastmath=_FASTMATH, nogil=True)
def cast_fans_serial(tab, offs, rows, cols, frame, origins, theta0, beams, max_range, out):
    """Fans of beams: ``out[p, b]`` [m] from ``origins[p]`` [m] along ``theta0[p] + beams[b]`` [rad], map frame.

    The tables and ``frame`` as in :func:`cast_rays_serial`. Each beam's
    direction is the fan's rotated by the beam's (one rotation instead of two
    trigonometric calls per beam; the same direction to rounding).
    """
    n_beams = beams.shape[0]
    max_t = max_range * frame[6]
    view = _borrowed(tab)
    cb = np.cos(beams)
    sb = np.sin(beams)
    for p in range(theta0.shape[0]):
        x, y = _to_grid(frame, origins[p, 0], origins[p, 1])
        c0 = math.cos(theta0[p] - frame[4])
        s0 = math.sin(theta0[p] - frame[4])
        for b in range(n_beams):
            dx = c0 * cb[b] - s0 * sb[b]
            dy = s0 * cb[b] + c0 * sb[b]
            t = cast_one_lines(view, offs, rows, cols, x, y, dx, dy, max_t)
            out[p, b] = _to_range(t, max_t, frame, max_range)


@njit(cache=True, fastmath=_FASTMATH, parallel=True, nogil=True)
def cast_fans_parallel(tab, offs, rows, cols, frame, origins, theta0, beams, max_range, out):
    """Threaded :func:`cast_fans_serial`, parallel over all ``P * B`` rays (same results)."""
    n_beams = beams.shape[0]
    n_poses = theta0.shape[0]
    max_t = max_range * frame[6]
    view = _borrowed(tab)
    cb = np.cos(beams)
    sb = np.sin(beams)
    pose = np.empty((n_poses, 4))
    for p in prange(n_poses):
        pose[p, 0], pose[p, 1] = _to_grid(frame, origins[p, 0], origins[p, 1])
        pose[p, 2] = math.cos(theta0[p] - frame[4])
        pose[p, 3] = math.sin(theta0[p] - frame[4])
    for k in prange(n_poses * n_beams):
        p = k // n_beams
        b = k - p * n_beams
        c0 = pose[p, 2]
        s0 = pose[p, 3]
        dx = c0 * cb[b] - s0 * sb[b]
        dy = s0 * cb[b] + c0 * sb[b]
        t = cast_one_lines(view, offs, rows, cols, pose[p, 0], pose[p, 1], dx, dy, max_t)
        out[p, b] = _to_range(t, max_t, frame, max_range)
