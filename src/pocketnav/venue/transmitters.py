"""The venue's transmitter table: floor, position with uncertainty, and a log-distance model where
one fits, from the survey's fingerprint rows.

For each transmitter (a column of the fingerprint map):

1. **Floor**: the floor of its strongest measurement.
2. **Start**: the centroid of the map positions of that floor weighted by ``10^(RSS/10)`` over its
   ``TX_TOP`` strongest measurements (the weighted spread is the centroid's uncertainty).
3. **Log-distance fit** (when it is heard at ``MIN_FIT_ROWS`` positions of its floor spanning at
   least ``MIN_SPAN_M``): ``RSS = P0 - 10 n log10(sqrt(|p - a|^2 + H^2))`` over the position ``a``,
   ``P0`` and ``n`` by robust least squares (``scipy.optimize.least_squares``, soft-L1 loss with a
   ``F_SCALE_DB`` scale), ``H = 1 m`` (the phone is not at the transmitter's height). The fit is
   kept when ``n`` lies in ``[N_MIN, N_MAX]``; its position uncertainty is the square root of the
   trace of the position block of ``sigma^2 (J^T J)^-1`` (``sigma`` = the residuals' robust
   standard deviation). Otherwise the centroid stays, and the entry says why.
4. **Documented beacons** keep their documented position and floor; the estimate and the distance
   between the two are reported (a beacon that moved shows up there).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from pocketnav.venue.model import Fingerprints

FloatArray = NDArray[np.float64]

TX_TOP = 10
MIN_FIT_ROWS = 12
MIN_SPAN_M = 5.0
F_SCALE_DB = 4.0
N_MIN, N_MAX = 1.0, 6.0
HEIGHT_M = 1.0


def _centroid(xy: FloatArray, rss: FloatArray) -> tuple[FloatArray, float]:
    top = np.argsort(rss)[::-1][:TX_TOP]
    w = 10.0 ** (rss[top] / 10.0)
    p = (w[:, None] * xy[top]).sum(axis=0) / w.sum()
    return p, float(np.sqrt(np.sum(w * np.sum((xy[top] - p) ** 2, axis=1)) / w.sum()))


def fit_log_distance(xy: FloatArray, rss: FloatArray, start: FloatArray) -> dict[str, Any] | None:
    """Robust log-distance fit (module docstring); None when it does not fit."""
    from scipy.optimize import least_squares

    def resid(q: FloatArray) -> FloatArray:
        d = np.sqrt(np.sum((xy - q[:2]) ** 2, axis=1) + HEIGHT_M ** 2)
        return np.asarray(q[2] - 10.0 * q[3] * np.log10(d) - rss)

    x0 = np.array([start[0], start[1], float(rss.max()) + 5.0, 2.5])
    r = least_squares(resid, x0, loss="soft_l1", f_scale=F_SCALE_DB)
    if not r.success or not N_MIN <= r.x[3] <= N_MAX:
        return None
    res = resid(r.x)
    sigma = float(1.4826 * np.median(np.abs(res - np.median(res))))
    try:
        cov = np.linalg.inv(r.jac.T @ r.jac) * max(sigma, 0.5) ** 2
    except np.linalg.LinAlgError:
        return None
    return {"xy": r.x[:2], "p0_dbm": float(r.x[2]), "exponent": float(r.x[3]),
            "sigma_db": sigma, "sigma_m": float(np.sqrt(max(cov[0, 0] + cov[1, 1], 0.0)))}


def transmitter_table(fp: Fingerprints, documented: dict[str, dict[str, Any]] | None = None
                      ) -> dict[str, dict[str, Any]]:
    """Per transmitter: floor, position, uncertainty and model (module docstring)."""
    out: dict[str, dict[str, Any]] = {}
    for j, tx in enumerate(fp.transmitters):
        col = fp.rss_dbm[:, j]
        heard = np.flatnonzero(np.isfinite(col))
        if not len(heard):
            continue
        fl = int(fp.floor[heard[np.argmax(col[heard])]])
        on = heard[fp.floor[heard] == fl]
        xy, rss = fp.xy_m[on], col[on]
        p, spread = _centroid(xy, rss)
        e: dict[str, Any] = {"floor": fl, "n_heard": int(len(heard)),
                             "max_rss_dbm": float(col[heard].max())}
        span = float(np.max(np.ptp(xy, axis=0))) if len(xy) else 0.0
        fit = fit_log_distance(xy, rss, p) if len(on) >= MIN_FIT_ROWS and span >= MIN_SPAN_M \
            else None
        if fit is not None:
            p = fit["xy"]
            e.update({"source": "log-distance fit", "sigma_m": round(fit["sigma_m"], 2),
                      "p0_dbm": round(fit["p0_dbm"], 2), "exponent": round(fit["exponent"], 3),
                      "sigma_db": round(fit["sigma_db"], 2)})
        else:
            why = (f"heard at {len(on)} positions spanning {span:.1f} m of its floor" if
                   len(on) < MIN_FIT_ROWS or span < MIN_SPAN_M else
                   f"no log-distance fit with an exponent in [{N_MIN}, {N_MAX}]")
            e.update({"source": "RSS-weighted centroid", "sigma_m": round(spread, 2),
                      "no_model": why})
        e.update({"x_m": round(float(p[0]), 2), "y_m": round(float(p[1]), 2)})
        doc = (documented or {}).get(tx)
        if doc is not None:
            d = float(np.hypot(doc["x_m"] - p[0], doc["y_m"] - p[1]))
            e.update({"estimate_xy_m": [e["x_m"], e["y_m"]], "estimate_floor": fl,
                      "x_m": doc["x_m"], "y_m": doc["y_m"], "floor": int(doc["floor"]),
                      "position_source": "documented", "documented_vs_estimate_m": round(d, 2)})
        out[tx] = e
    return out
