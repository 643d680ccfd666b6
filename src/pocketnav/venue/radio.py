"""Radio-only positions from the venue's transmitter table: WLS on the learnt transmitters.

For each 1 s epoch after the start, every transmitter of the current barometric floor that has a
log-distance model in the venue (:mod:`pocketnav.venue.transmitters`: ``P0``, exponent ``n``,
``sigma_db``) and is heard in the epoch's causal window gives a range
``d = 10^((P0 - RSS) / (10 n))``, made horizontal ``d_h = sqrt(max(d^2 - H^2, MIN_H_M^2))`` with
``H`` the model's height offset, and a standard deviation ``sigma_d = d ln(10) sigma_db / (10 n)``.
Epochs with at least 3 such transmitters are solved by :func:`pocketnav.rss.wls.wls_csr`; a
degenerate geometry gives no fix.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from pocketnav.rss.wls import wls_csr
from pocketnav.venue.model import Venue
from pocketnav.venue.transmitters import HEIGHT_M
from pocketnav.venue.walk import Walk

FloatArray = NDArray[np.float64]

WINDOW_S = 4.0
MIN_H_M = 1.0


def wls_fixes(walk: Walk, venue: Venue, t_from_s: float,
              floor_at: Callable[[FloatArray], NDArray[np.int64]] | None = None
              ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Times, WLS positions and their covariances of the epochs after ``t_from_s`` with a fix
    (module docstring); ``floor_at`` gives the floor at the epochs' times (default: the
    transmitters of every floor are used)."""
    tx = {k: e for k, e in venue.transmitters.items() if "exponent" in e}
    kinds = sorted({k.split(":", 1)[0] for k in tx})
    if not kinds:
        return np.zeros(0), np.zeros((0, 2)), np.zeros((0, 2, 2))
    v = walk.vectors({k: WINDOW_S for k in kinds})
    after = v.t_s > t_from_s
    t, rss = v.t_s[after], v.rss_dbm[after]
    floors = None if floor_at is None else floor_at(t)
    cols = [j for j, c in enumerate(v.transmitters) if c in tx]
    off, anc, axy, d, s = [0], [], [], [], []
    for e in range(len(t)):
        for j in cols:
            r = rss[e, j]
            m = tx[v.transmitters[j]]
            if not np.isfinite(r) or (floors is not None and m["floor"] != floors[e]):
                continue
            n = m["exponent"]
            dist = 10.0 ** ((m["p0_dbm"] - r) / (10.0 * n))
            dh = np.sqrt(max(dist ** 2 - HEIGHT_M ** 2, MIN_H_M ** 2))
            anc.append(j)
            axy.append((m["x_m"], m["y_m"]))
            d.append(dh)
            s.append(max(dist * np.log(10.0) * m["sigma_db"] / (10.0 * n), 0.5))
        off.append(len(d))
    if not d:
        return np.zeros(0), np.zeros((0, 2)), np.zeros((0, 2, 2))
    res = wls_csr(np.array(off), np.array(anc), np.array(axy, dtype=float), np.array(d),
                  np.array(s))
    ok = np.isfinite(res.xy_m[:, 0]) & ~res.degenerate
    return t[ok], res.xy_m[ok], res.cov_m2[ok]
