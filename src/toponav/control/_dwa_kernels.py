"""Numba kernel: exact contact distance and clearance of circular arcs against points.

A candidate ``(v, w)`` drives the robot's centre from the origin of
``base_link`` (heading +x) along a circle of radius ``|v / w|`` centred at
``(0, v / w)`` (a straight line when ``w`` is ~0). For every obstacle point
the distance travelled before the disc of radius ``r_contact`` around the
centre first touches it is found in closed form (law of cosines on the
circle), so the check is exact however coarse the time step would have been.
"""

from __future__ import annotations

import numpy as np
from numba import njit

TWO_PI = 2.0 * np.pi
STRAIGHT_RADIUS = 1e4


@njit(cache=True)
def arc_checks(v, w, length, px, py, d0, r_contact, r_body, clear_cap):
    """Contact distance and clearance for each candidate arc.

    Parameters
    ----------
    v, w
        ``(N,)`` candidate speeds [m/s] (``v >= 0``) and turn rates [rad/s].
    length
        ``(N,)`` arc length [m] to check for each candidate.
    px, py
        ``(M,)`` obstacle points [m] in ``base_link``.
    d0
        ``(M,)`` their current distances [m] from the robot's centre.
    r_contact
        ``(M,)`` contact radius [m] per point: the robot must keep its centre
        farther than this from the point.
    r_body
        Robot radius [m]; clearance is measured from the body's edge.
    clear_cap
        Clearances are reported up to this value [m] (farther counts the same).

    Returns
    -------
    s_free, clearance
        ``(N,)`` distance [m] along each arc to the first contact (``inf``:
        none within one turn of the circle / ever for a line), and the
        smallest body clearance [m] along the first ``length`` metres,
        capped at ``clear_cap``.
    """
    n = v.shape[0]
    m = px.shape[0]
    s_free = np.full(n, np.inf)
    clearance = np.full(n, clear_cap)
    dmin0 = np.inf
    for j in range(m):
        dmin0 = min(dmin0, d0[j])
    gate = r_body + clear_cap
    for i in range(n):
        vi = v[i]
        wi = w[i]
        L = length[i]
        if vi <= 0.0:
            # Turning on the spot does not move the disc.
            clearance[i] = min(clear_cap, dmin0 - r_body)
            continue
        straight = abs(wi) * STRAIGHT_RADIUS <= vi
        sf = np.inf
        cl = gate
        if straight:
            for j in range(m):
                x = px[j]
                y = py[j]
                ay = abs(y)
                rp = r_contact[j]
                if ay >= cl and ay >= rp:
                    continue  # neither a contact nor a new closest point: the line is at least ay away
                if ay < rp:
                    h = np.sqrt(rp * rp - y * y)
                    if x + h > 0.0:
                        s_in = x - h
                        if s_in < 0.0:
                            s_in = 0.0
                        if s_in < sf:
                            sf = s_in
                if x < 0.0:
                    dist = d0[j]
                elif x <= L:
                    dist = ay
                else:
                    dist = np.sqrt((x - L) ** 2 + y * y)
                if dist < cl:
                    cl = dist
        else:
            R = vi / abs(wi)
            sgn = 1.0 if wi > 0.0 else -1.0
            phi_end = min(L / R, TWO_PI)
            ex = R * np.sin(phi_end)
            ey = R * (1.0 - np.cos(phi_end))
            for j in range(m):
                x = px[j]
                y = py[j] * sgn  # mirror right turns onto left turns
                qx = x
                qy = y - R
                rho = np.sqrt(qx * qx + qy * qy)
                gap = abs(rho - R)
                rp = r_contact[j]
                if gap >= cl and gap >= rp:
                    continue  # neither a contact nor a new closest point: the circle is at least gap away
                delta = np.arctan2(qy, qx) + 0.5 * np.pi
                if delta < 0.0:
                    delta += TWO_PI
                elif delta >= TWO_PI:
                    delta -= TWO_PI
                if gap < rp:
                    if rho <= 0.0:
                        s_in = 0.0
                    else:
                        c = (R * R + rho * rho - rp * rp) / (2.0 * R * rho)
                        if c <= -1.0:
                            s_in = 0.0
                        else:
                            beta = np.arccos(min(c, 1.0))
                            phi_in = delta - beta
                            if phi_in < 0.0 or delta + beta >= TWO_PI:
                                s_in = 0.0  # the start lies in the contact interval
                            else:
                                s_in = R * phi_in
                    if s_in < sf:
                        sf = s_in
                if delta <= phi_end:
                    dist = gap
                else:
                    dist = min(d0[j], np.sqrt((x - ex) ** 2 + (y - ey) ** 2))
                if dist < cl:
                    cl = dist
        s_free[i] = sf
        clearance[i] = min(clear_cap, cl - r_body)
    return s_free, clearance
