"""Numba kernels of the 2.5D camera renderer.

Everything works in the grid's own frame, in cell units for positions
(``x`` along columns, ``y`` along rows, cell ``[r, c]`` covers
``[c, c+1) x [r, r+1)``) and in metres for heights and wall coordinates.
The public wrapper is :mod:`toponav.sim.camera`; the wall layout comes from
:mod:`toponav.sim.textures`.

Wall faces are numbered by the side of the solid cell they lie on:
0 = the cell's -x side (seen by a ray moving +x), 1 = +x side, 2 = -y side,
3 = +y side.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from toponav.maps._raycast_kernels import dda_axis

# -- panel table columns (see toponav.sim.textures) --------------------------------------
PN_FACE = 0
PN_ORIGIN = 1  # along-face coordinate [cells] where the panel's s = 0
PN_SIGN = 2  # s [m] = sign * (along - origin) * resolution
PN_LENGTH = 3  # [m]
PN_KIND = 4  # 0 wallpaper, 1 painted wall with a poster
PN_TEX = 5
PN_U0 = 6  # texel offsets of the wallpaper
PN_V0 = 7
PN_SCALE = 8  # texels per metre (level 0)
PN_TINT = 9  # 9, 10, 11: colour multipliers
PN_PAINT = 12  # 12, 13, 14: paint colour
PN_SA = 15  # poster rectangle: s from PN_SA to PN_SB, z from PN_ZA to PN_ZB [m]
PN_SB = 16
PN_ZA = 17
PN_ZB = 18
PN_PTEX = 19  # poster picture
N_PANEL_COLS = 20

# -- scalar parameters of one frame ------------------------------------------------------
P_X = 0  # camera position [cells], grid frame
P_Y = 1
P_TH = 2  # camera heading [rad], grid frame
P_RES = 3  # [m / cell]
P_CY = 4  # horizon row [px]
P_HC = 5  # optical centre height [m]
P_HW = 6  # wall height [m]
P_MAXT = 7  # max range [cells]
P_AMBIENT = 8
P_FALLOFF = 9  # [m]
P_SUN = 10
P_SUX = 11  # unit vector towards the sun, horizontal part, grid frame
P_SUY = 12
P_TANEL = 13  # tan(sun elevation)
P_SINEL = 14
P_COSEL = 15
P_PERIOD = 16  # skylight period [m]
P_FILL = 17  # skylight fill fraction
P_GAIN_R = 18  # gain * tint
P_GAIN_G = 19
P_GAIN_B = 20
P_NOISE = 21  # noise std [grey levels]
P_GX0 = 22  # grid origin in the grid frame is (0, 0); these hold the world offset of skylights [m]
P_GY0 = 23
N_PARAMS = 24

_NO_HIT = -1
_IN_SOLID = -2
_MIP_LEVELS = 5
_FLOOR_TILE = 0.5  # [m]
_CEIL_TILE = 0.6  # [m]
_DETAIL_SCALE = 160.0  # detail texels per metre on the floor
_LUT_N = 4096


@njit(cache=True, nogil=True)
def cast_column(solid, x0, y0, dx, dy, max_t):
    """First solid cell along a ray: ``(t [cells], face, row, col)``; face -1 without a hit."""
    rows, cols = solid.shape
    if not (0.0 <= x0 < cols and 0.0 <= y0 < rows):
        return max_t, _NO_HIT, -1, -1
    ix = int(math.floor(x0))
    iy = int(math.floor(y0))
    if solid[iy, ix]:
        return 0.0, _IN_SOLID, iy, ix
    sx, tmx, tdx = dda_axis(x0, dx, ix)
    sy, tmy, tdy = dda_axis(y0, dy, iy)
    while True:
        if tmx < tmy:
            t = tmx
            ix += sx
            tmx += tdx
            face = 0 if sx > 0 else 1
        else:
            t = tmy
            iy += sy
            tmy += tdy
            face = 2 if sy > 0 else 3
        if t > max_t:
            return max_t, _NO_HIT, -1, -1
        if ix < 0 or iy < 0 or ix >= cols or iy >= rows:
            return max_t, _NO_HIT, -1, -1
        if solid[iy, ix]:
            return t, face, iy, ix


@njit(cache=True, nogil=True)
def cast_columns(solid, face_panel, x0, y0, th, col_bearing, max_t, dist, face, panel):
    """Per column: distance [cells], face and panel of the first wall (``max_t``, -1, -1 without one)."""
    for u in range(col_bearing.shape[0]):
        b = th + col_bearing[u]
        t, f, r, c = cast_column(solid, x0, y0, math.cos(b), math.sin(b), max_t)
        dist[u] = t
        face[u] = f
        panel[u] = face_panel[f, r, c] if f >= 0 else -1


@njit(cache=True, nogil=True)
def free_run(solid, x0, y0, dx, dy, max_t):
    """Distance [cells] from ``(x0, y0)`` along ``(dx, dy)`` to the first solid cell, at most ``max_t``."""
    t, face, r, c = cast_column(solid, x0, y0, dx, dy, max_t)
    if face == _NO_HIT:
        return max_t
    return t


@njit(cache=True, nogil=True)
def sun_maps(solid, face_panel, ux, uy, max_t, face_out, floor_out):
    """Free run towards the sun from every wall face centre and every free cell centre.

    ``face_out`` ``(4, rows, cols)`` float32 [cells] (1e30 where there is no
    face), ``floor_out`` ``(rows, cols)`` float32 [cells] (0 in solid cells).
    """
    rows, cols = solid.shape
    eps = 1e-4
    for r in range(rows):
        for c in range(cols):
            if solid[r, c]:
                floor_out[r, c] = 0.0
            else:
                floor_out[r, c] = free_run(solid, c + 0.5, r + 0.5, ux, uy, max_t)
            for f in range(4):
                if face_panel[f, r, c] < 0:
                    face_out[f, r, c] = 1e30
                    continue
                if f == 0:
                    px, py, nx, ny = c - eps, r + 0.5, -1.0, 0.0
                elif f == 1:
                    px, py, nx, ny = c + 1 + eps, r + 0.5, 1.0, 0.0
                elif f == 2:
                    px, py, nx, ny = c + 0.5, r - eps, 0.0, -1.0
                else:
                    px, py, nx, ny = c + 0.5, r + 1 + eps, 0.0, 1.0
                if nx * ux + ny * uy <= 0.0:
                    face_out[f, r, c] = 0.0
                else:
                    face_out[f, r, c] = free_run(solid, px, py, ux, uy, max_t)


@njit(cache=True, nogil=True, inline="always")
def _frac(a):
    return a - math.floor(a)


@njit(cache=True, nogil=True, inline="always")
def _pane(xm, ym, period, fill):
    return _frac(xm / period) < fill and _frac(ym / period) < fill


@njit(cache=True, nogil=True, inline="always")
def _hash(k):
    # splitmix64 finaliser (uint64 arithmetic wraps)
    z = k + np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit(cache=True, nogil=True, inline="always")
def _tile_hash(i, j, salt):
    h = _hash(np.uint64((i * 73856093) ^ (j * 19349663) ^ salt))
    return float(h & np.uint64(0xFFFFFF)) / 16777215.0


@njit(cache=True, nogil=True, inline="always")
def _level(footprint_texels):
    # floor(log2(footprint)) clamped to the mip levels, without a log
    if footprint_texels < 2.0:
        return 0
    if footprint_texels < 4.0:
        return 1
    if footprint_texels < 8.0:
        return 2
    if footprint_texels < 16.0:
        return 3
    return 4


@njit(cache=True, nogil=True, inline="always")
def _sample(tex, tex_off, side, tid, lv, tu, tv):
    """Texel ``(tu, tv)`` (level-0 units, wrapped) of texture ``tid`` at mip level ``lv``: rgb in [0, 1].

    ``tex`` holds every level flat: level ``l`` is ``(n, side >> l, side >> l, 3)``
    uint8 starting at ``tex_off[l]``.
    """
    n = side >> lv
    m = n - 1  # sides are powers of two: a mask wraps negative indices too
    inv = 1.0 / (1 << lv)
    iu = int(math.floor(tu * inv)) & m
    iv = int(math.floor(tv * inv)) & m
    i = tex_off[lv] + ((tid * n + iv) * n + iu) * 3
    return tex[i] * (1.0 / 255.0), tex[i + 1] * (1.0 / 255.0), tex[i + 2] * (1.0 / 255.0)


@njit(cache=True, nogil=True, inline="always")
def _detail(det, det_off, side, lv, tu, tv):
    """Grey detail value at ``(tu, tv)`` (level-0 texels, wrapped), level ``lv``; flat like :func:`_sample`."""
    n = side >> lv
    m = n - 1
    inv = 1.0 / (1 << lv)
    return det[det_off[lv] + (int(math.floor(tv * inv)) & m) * n + (int(math.floor(tu * inv)) & m)]


@njit(cache=True, nogil=True, fastmath=True)
def render(
    out,
    solid,
    face_panel,
    panels,
    sun_face,
    sun_floor,
    tex,
    tex_off,
    det,
    det_off,
    side,
    col_bearing,
    col_k,
    col_step,
    lut,
    prm,
    noise_table,
    noise_cols,
):
    """Render one frame into ``out`` ``(H, W, 3)`` uint8.

    ``tex``/``tex_off`` and ``det``/``det_off``: the textures and the grey
    detail texture, every mip level flat (see :func:`_sample`), level-0 side ``side``.
    ``col_bearing``, ``col_k``, ``col_step`` ``(W,)``: each column's bearing
    [rad] in the camera frame, vertical scale ``k`` [px] and bearing step
    [rad / px]; ``lut`` ``(4096,)``: the response curve on [0, 1];
    ``prm``: the frame's scalars (``P_*``). Sensor noise: channel ``ch`` of
    pixel ``(v, u)`` gets ``noise_table[(noise_cols[u] + 3 * v + ch) % len]``
    times the noise std; the table holds standard normal draws and has a
    power-of-two length longer than a column, and each frame draws its own
    column offsets, so the reads run along the table (the pixel loop goes
    down each column) and no column repeats a draw.
    """
    H, W = out.shape[0], out.shape[1]
    rows, cols = solid.shape
    x0 = prm[P_X]
    y0 = prm[P_Y]
    th = prm[P_TH]
    res = prm[P_RES]
    cy = prm[P_CY]
    hc = prm[P_HC]
    hw = prm[P_HW]
    max_t = prm[P_MAXT]
    max_d = max_t * res
    amb = prm[P_AMBIENT]
    inv_fall2 = 1.0 / (prm[P_FALLOFF] * prm[P_FALLOFF])
    sun = prm[P_SUN]
    sux = prm[P_SUX]
    suy = prm[P_SUY]
    tan_el = prm[P_TANEL]
    sin_el = prm[P_SINEL]
    cos_el = prm[P_COSEL]
    period = prm[P_PERIOD]
    fill = prm[P_FILL]
    gr = prm[P_GAIN_R]
    gg = prm[P_GAIN_G]
    gb = prm[P_GAIN_B]
    noise = prm[P_NOISE]
    gx0 = prm[P_GX0]
    gy0 = prm[P_GY0]
    nlut = lut.shape[0] - 1
    s_floor_sun = hw / tan_el if sun > 0.0 else 0.0
    vals = np.empty(3)
    nmask = noise_table.shape[0] - 1
    for u in range(W):
        b = th + col_bearing[u]
        dx = math.cos(b)
        dy = math.sin(b)
        t, face, hr, hcol = cast_column(solid, x0, y0, dx, dy, max_t)
        hit = face >= 0
        k = col_k[u]
        step = col_step[u]
        d = t * res
        if face == _IN_SOLID:
            for v in range(H):
                for ch in range(3):
                    out[v, u, ch] = 20
            continue
        # wall-point quantities shared by the column
        gx = 0.0
        gy = 0.0
        pid = 0
        s = 0.0
        plen = 1.0
        kind = 0
        scale = 1.0
        lv = 0
        lamp = 0.0
        shade = 1.0
        cosn = 0.0
        sun_free = 0.0
        seam = False
        if hit:
            gx = x0 + t * dx
            gy = y0 + t * dy
            along = gy if face < 2 else gx
            pid = face_panel[face, hr, hcol]
            s = panels[pid, PN_SIGN] * (along - panels[pid, PN_ORIGIN]) * res
            plen = panels[pid, PN_LENGTH]
            kind = int(panels[pid, PN_KIND])
            scale = panels[pid, PN_SCALE]
            lv = _level(max(d / k, d * step) * scale)
            lamp = amb / (1.0 + d * d * inv_fall2)
            nx = 0.0
            ny = 0.0
            if face < 2:
                nx = -1.0 if face == 0 else 1.0
            else:
                shade = 0.82
                ny = -1.0 if face == 2 else 1.0
            cosn = nx * sux + ny * suy
            sun_free = sun_face[face, hr, hcol] * res
            v_top = cy - k * (hw - hc) / max(d, 1e-6)
            v_bot = cy + k * hc / max(d, 1e-6)
            seam = s < 0.015 or s > plen - 0.015
        else:
            v_top = 1e9
            v_bot = -1e9
        for v in range(H):
            tz = (cy - v) / k
            r = 0.0
            g = 0.0
            bl = 0.0
            if hit and v >= v_top and v <= v_bot:
                z = hc + d * tz
                if z < 0.08:
                    r, g, bl = 0.22, 0.19, 0.17
                elif kind == 0:
                    tu = panels[pid, PN_U0] + s * scale
                    tv = panels[pid, PN_V0] + (hw - z) * scale
                    r, g, bl = _sample(tex, tex_off, side, int(panels[pid, PN_TEX]), lv, tu, tv)
                    r *= panels[pid, PN_TINT]
                    g *= panels[pid, PN_TINT + 1]
                    bl *= panels[pid, PN_TINT + 2]
                else:
                    sa = panels[pid, PN_SA]
                    sb = panels[pid, PN_SB]
                    za = panels[pid, PN_ZA]
                    zb = panels[pid, PN_ZB]
                    if sa <= s <= sb and za <= z <= zb:
                        bw = 0.035
                        if s < sa + bw or s > sb - bw or z < za + bw or z > zb - bw:
                            r, g, bl = 0.1, 0.08, 0.07
                        else:
                            n0 = side
                            tu = (s - sa - bw) / (sb - sa - 2 * bw) * n0
                            tv = (zb - bw - z) / (zb - za - 2 * bw) * n0
                            plv = _level(max(d / k, d * step) * n0 / (sb - sa))
                            r, g, bl = _sample(tex, tex_off, side, int(panels[pid, PN_PTEX]), plv, tu, tv)
                    else:
                        dt = _detail(det, det_off, side, lv, s * scale, (hw - z) * scale)
                        m = 1.0 + 0.06 * dt
                        r = panels[pid, PN_PAINT] * m
                        g = panels[pid, PN_PAINT + 1] * m
                        bl = panels[pid, PN_PAINT + 2] * m
                if seam:
                    r *= 0.55
                    g *= 0.55
                    bl *= 0.55
                light = lamp * shade
                if sun > 0.0 and cosn > 0.0:
                    sr = (hw - z) / tan_el
                    if sr < sun_free:
                        qx = gx * res + sr * sux + gx0
                        qy = gy * res + sr * suy + gy0
                        if _pane(qx, qy, period, fill):
                            light += sun * cosn * cos_el
                r *= light
                g *= light
                bl *= light
            elif tz < 0.0:
                df = hc / -tz
                if df < max_d:
                    fxc = x0 + df / res * dx
                    fyc = y0 + df / res * dy
                    fr = int(math.floor(fyc))
                    fc = int(math.floor(fxc))
                    if 0 <= fr < rows and 0 <= fc < cols:
                        xm = fxc * res
                        ym = fyc * res
                        ti = int(math.floor(xm / _FLOOR_TILE))
                        tj = int(math.floor(ym / _FLOOR_TILE))
                        var = 0.85 + 0.3 * _tile_hash(ti, tj, 7)
                        fx = _frac(xm / _FLOOR_TILE)
                        fy = _frac(ym / _FLOOR_TILE)
                        if fx < 0.03 or fy < 0.03:
                            var *= 0.7
                        foot = max(df * step, df * df / (hc * k)) * _DETAIL_SCALE
                        dt = _detail(det, det_off, side, _level(foot), xm * _DETAIL_SCALE, ym * _DETAIL_SCALE)
                        m = var * (1.0 + 0.12 * dt)
                        light = amb / (1.0 + df * df * inv_fall2)
                        if sun > 0.0 and sun_floor[fr, fc] * res > s_floor_sun:
                            if _pane(xm + s_floor_sun * sux + gx0, ym + s_floor_sun * suy + gy0, period, fill):
                                light += sun * sin_el
                        r = 0.50 * m * light
                        g = 0.46 * m * light
                        bl = 0.40 * m * light
            else:
                if tz > 0.0:
                    dc = (hw - hc) / tz
                else:
                    dc = 1e9
                if dc < max_d:
                    cxm = (x0 + dc / res * dx) * res
                    cym = (y0 + dc / res * dy) * res
                    light = amb / (1.0 + dc * dc * inv_fall2)
                    if _pane(cxm + gx0, cym + gy0, period, fill):
                        if sun > 0.0:
                            e = 0.6 + 0.5 * sun
                            r, g, bl = 0.9 * e, 0.95 * e, 1.0 * e
                        else:
                            r, g, bl = 0.10, 0.11, 0.14
                    else:
                        ti = int(math.floor(cxm / _CEIL_TILE))
                        tj = int(math.floor(cym / _CEIL_TILE))
                        if ti % 4 == 0 and tj % 3 == 0:
                            r, g, bl = 1.3, 1.25, 1.15
                        else:
                            fx = _frac(cxm / _CEIL_TILE)
                            fy = _frac(cym / _CEIL_TILE)
                            base = 0.8 if (fx < 0.025 or fy < 0.025) else 0.88
                            r = base * light
                            g = base * light
                            bl = base * 0.97 * light
            vals[0] = r * gr
            vals[1] = g * gg
            vals[2] = bl * gb
            nidx = noise_cols[u] + 3 * v
            for ch in range(3):
                x = vals[ch]
                if x < 0.0:
                    x = 0.0
                elif x > 1.0:
                    x = 1.0
                y = lut[int(x * nlut + 0.5)] * 255.0
                if noise > 0.0:
                    y += noise * noise_table[(nidx + ch) & nmask]
                if y < 0.0:
                    y = 0.0
                elif y > 255.0:
                    y = 255.0
                out[v, u, ch] = np.uint8(y + 0.5) if y < 254.5 else np.uint8(255)
