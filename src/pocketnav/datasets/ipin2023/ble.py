"""ipin2023 BLE checks: path-loss ranging fitted on the outbound half, WLS fixes and the
power-weighted centroid on the return half (package docstring: "BLE ranging", "BLE WLS")."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from pocketnav.datasets.ipin2023._common import (
    DEFAULT,
    NAME,
    FloatArray,
    Ipin2023Config,
    _floors,
    _landmarks,
    _split_time,
    _stats,
    _walk_floor,
)
from pocketnav.epochs import epoch_times, n_epochs
from pocketnav.errors import InputError
from pocketnav.reference import reference_positions
from pocketnav.session import Session


def ble_ranges(session: Session, config: Ipin2023Config = DEFAULT) -> dict[str, FloatArray]:
    """Per BLE advertisement inside the reference interval: time, beacon index, RSS, true distance.

    Returns
    -------
    dict of (R,) arrays
        ``t_s``, ``anchor`` (row in ``session.anchors``), ``rss_dbm``, ``d_m`` (3-D reference
        distance), ``dz_m`` (vertical offset).
    """
    ble, anc = session.wifi.get("ble"), session.anchors
    empty = {k: np.zeros(0) for k in ("t_s", "anchor", "rss_dbm", "d_m", "dz_m")}
    if ble is None or anc is None or not len(ble):
        return empty
    idx = anc.index_of(ble.anchor_id)
    ref = reference_positions(_landmarks(session), ble.t_s)
    ok = (idx >= 0) & np.all(np.isfinite(ref), axis=1)
    if not ok.any():
        return empty
    i = idx[ok]
    dz = config.level_height_m * (_floors(anc)[i] - _walk_floor(session))
    dxy = ref[ok] - anc.xy_m[i]
    d = np.sqrt(np.sum(dxy * dxy, axis=1) + dz * dz)
    return {"t_s": ble.t_s[ok], "anchor": i.astype(float), "rss_dbm": ble.rss_dbm[ok], "d_m": d,
            "dz_m": dz.astype(float)}


def _identity_check(session: Session, rg: dict[str, FloatArray], k: int,
                    config: Ipin2023Config) -> dict[str, Any]:
    """Does the beacon's RSS fall with the distance to its documented location?

    Pearson correlation of RSS with ``log10 d`` (negative when the location is right) for the
    documented location and for every location of the beacon table; the best (most negative)
    location is reported, and ``ambiguous`` when the runner-up is within 0.1 of it.
    """
    m = rg["anchor"] == k
    if m.sum() < 10:
        return {"corr_rss_log10d": None}
    ref = reference_positions(_landmarks(session), rg["t_s"][m])
    wf = _walk_floor(session)
    corr = {}
    for b in session.meta.get("ble_locations_local", []):
        dz = config.level_height_m * (b["floor"] - wf)
        d = np.sqrt((ref[:, 0] - b["x_m"]) ** 2 + (ref[:, 1] - b["y_m"]) ** 2 + dz * dz)
        if np.ptp(d) > 0 and np.ptp(rg["rss_dbm"][m]) > 0:
            corr[b["ble_id"]] = float(np.corrcoef(np.log10(d), rg["rss_dbm"][m])[0, 1])
    own = float(np.corrcoef(np.log10(rg["d_m"][m]), rg["rss_dbm"][m])[0, 1]) \
        if np.ptp(rg["d_m"][m]) > 0 and np.ptp(rg["rss_dbm"][m]) > 0 else None
    out: dict[str, Any] = {"corr_rss_log10d": own}
    if corr:
        ranked = sorted(corr, key=corr.get)  # type: ignore[arg-type]
        out["best_location"] = ranked[0]
        out["best_corr"] = corr[ranked[0]]
        out["ambiguous"] = bool(len(ranked) > 1 and corr[ranked[1]] - corr[ranked[0]] < 0.1)
    return out


def _epoch_ranges(session: Session, model: Any, t_ep: FloatArray, config: Ipin2023Config):
    """CSR ranges per epoch from the median RSS per beacon in the window before each epoch end."""
    ble, anc = session.wifi["ble"], session.anchors
    if anc is None:
        raise InputError(f"{NAME}: no beacon table", session.path)
    idx = anc.index_of(ble.anchor_id)
    keep = idx >= 0
    t, a, r = ble.t_s[keep], idx[keep], ble.rss_dbm[keep]
    dz_all = config.level_height_m * (_floors(anc) - _walk_floor(session))
    offsets, anchor, axy, dh, sh, rss_med = [0], [], [], [], [], []
    lo = np.searchsorted(t, t_ep - config.window_s, side="left")
    hi = np.searchsorted(t, t_ep, side="right")
    for e in range(len(t_ep)):
        aa, rr = a[lo[e]:hi[e]], r[lo[e]:hi[e]]
        for k in np.unique(aa):
            rss = float(np.median(rr[aa == k]))
            rss_med.append(rss)
            d, s = model.distance(np.array([rss]))
            d3, s3 = float(d[0]), float(s[0])
            dzk = float(dz_all[k])
            h = max(np.sqrt(max(d3 * d3 - dzk * dzk, 0.0)), config.min_h_m)
            anchor.append(int(k))
            axy.append(anc.xy_m[k])
            dh.append(h)
            sh.append(max(s3 * d3 / h, 1e-3))
        offsets.append(len(anchor))
    return (np.array(offsets), np.array(anchor, dtype=np.int64), np.array(axy).reshape(-1, 2),
            np.array(dh), np.array(sh), np.array(rss_med))


def weighted_centroid(offsets: NDArray[np.int64], anchor_xy_m: FloatArray,
                      rss_dbm: FloatArray) -> FloatArray:
    """Baseline fix per epoch: beacon positions weighted by received power ``10^(RSS/10)`` (mW).

    Needs no ranging model, so it separates "the ranges are wrong" from "the beacons cannot place
    the walker". NaN rows for epochs without a beacon.
    """
    out = np.full((len(offsets) - 1, 2), np.nan)
    for e in range(len(offsets) - 1):
        a, b = offsets[e], offsets[e + 1]
        if b > a:
            w = 10.0 ** (rss_dbm[a:b] / 10.0)
            out[e] = (w[:, None] * anchor_xy_m[a:b]).sum(axis=0) / w.sum()
    return out


def _ep_grid(session: Session) -> FloatArray:
    t_start = session.t_start_s
    return epoch_times(t_start, n_epochs(t_start, session.t_end_s))


def check_ble(session: Session, config: Ipin2023Config = DEFAULT) -> tuple[dict[str, Any], dict]:
    """Path-loss ranging (fit outbound, test return) and WLS fixes against the reference.

    Returns
    -------
    metrics : dict
        JSON-ready (see module docstring).
    arrays : dict
        ``ranges`` (from :func:`ble_ranges`), ``model``, ``t_ep``, ``fix_xy_m``, ``ref_xy_m`` (for
        figures), ``fix_error_m`` (horizontal error of each fix, NaN at an epoch without one).
    """
    from pocketnav.rss import PathLossModel

    t0, tm, t1 = _split_time(session)
    rg = ble_ranges(session, config)
    anc = session.anchors
    out: dict[str, Any] = {
        "n_beacons_known": 0 if anc is None else len(anc),
        "n_advertisements": int(len(rg["t_s"])),
        "beacons_heard": {},
    }
    arrays: dict[str, Any] = {"ranges": rg}
    if anc is not None:
        for k, aid in enumerate(anc.anchor_id.tolist()):
            m = rg["anchor"] == k
            out["beacons_heard"][session.meta["ble_beacons"][aid]["ble_id"] or aid] = {
                "mac": aid, "floor": int(_floors(anc)[k]), "n": int(m.sum()),
                "median_rss_dbm": float(np.median(rg["rss_dbm"][m])) if m.any() else None,
                **_identity_check(session, rg, k, config)}
    fit = rg["t_s"] <= tm
    test = ~fit
    n_test_epochs = int(np.sum((_ep_grid(session) > tm) & (_ep_grid(session) <= t1)))
    if fit.sum() < 10 or len(np.unique(rg["d_m"][fit])) < 3:
        why = "too few BLE advertisements with a known beacon in the outbound half"
        out["status"] = why
        out["wls_test"] = {"n_epochs_total": n_test_epochs, "n_epochs_with_fix": 0,
                           "fix_share": 0.0, "reason": f"no BLE path-loss model: {why}"}
        return out, arrays
    corr = np.corrcoef(np.log10(rg["d_m"]), rg["rss_dbm"])[0, 1] if len(rg["d_m"]) > 2 else np.nan
    try:
        model = PathLossModel().fit(rg["rss_dbm"][fit], rg["d_m"][fit])
    except InputError as exc:  # e.g. alpha <= 0: the RSS does not fall with the documented distance
        why = f"no BLE path-loss model: {exc.detail}"
        out.update(status=why, corr_rss_log10d=float(corr),
                   pathloss={"fits": False, "reason": exc.detail, "n_fit": int(fit.sum())})
        out["wls_test"] = {"n_epochs_total": n_test_epochs, "n_epochs_with_fix": 0,
                           "fix_share": 0.0, "reason": why}
        return out, arrays
    arrays["model"] = model
    out["pathloss"] = {"fits": True, "p0_dbm": float(model.p0_dbm_), "alpha": float(model.alpha_),
                       "sigma_db": float(model.sigma_db_), "n_fit": int(fit.sum())}
    out["corr_rss_log10d"] = float(corr)
    if test.any():
        d_hat, _ = model.distance(rg["rss_dbm"][test])
        e = d_hat - rg["d_m"][test]
        el = np.log10(d_hat) - np.log10(rg["d_m"][test])
        out["ranging_test"] = {"n": int(test.sum()),
                               "median_abs_error_m": float(np.median(np.abs(e))),
                               "rmse_m": float(np.sqrt(np.mean(e * e))),
                               "bias_m": float(np.mean(e)),
                               "rmse_log10_d": float(np.sqrt(np.mean(el * el)))}
    # WLS on the 1 s grid of the return half
    from pocketnav.rss.wls import wls_csr

    t_ep = _ep_grid(session)
    t_ep = t_ep[(t_ep > tm) & (t_ep <= t1)]
    arrays["t_ep"] = t_ep
    if len(t_ep) == 0:
        out["wls_test"] = {"n_epochs": 0}
        return out, arrays
    off, anchor, axy, dh, sh, rss_med = _epoch_ranges(session, model, t_ep, config)
    res = wls_csr(off, anchor, axy, dh, sh)
    ref = reference_positions(_landmarks(session), t_ep)
    err = np.hypot(*(res.xy_m - ref).T)
    arrays.update(fix_xy_m=res.xy_m, ref_xy_m=ref, fix_error_m=err)
    cen = weighted_centroid(off, axy, rss_med)
    e_cen = np.hypot(*(cen - ref).T)
    out["centroid_test"] = {
        "all_epochs_with_a_beacon": _stats(e_cen),
        "epochs_with_wls_fix": _stats(np.where(np.isfinite(err), e_cen, np.nan)),
    }
    have = np.isfinite(err)
    st = _stats(err)
    st.update({"n_epochs_total": int(len(t_ep)), "n_epochs_with_fix": int(have.sum()),
               "fix_share": float(have.mean()),
               "n_degenerate": int(np.sum(res.degenerate & have)),
               "median_beacons_per_epoch": float(np.median(res.n_anchors)),
               "max_beacons_per_epoch": int(res.n_anchors.max())})
    if not have.any():
        st["reason"] = (f"at most {int(res.n_anchors.max())} beacons heard per epoch "
                        "(3 needed)")
    out["wls_test"] = st
    return out, arrays


def plot_ble(ax: Any, bx: Any, session: Session, arrays: dict[str, Any]) -> None:
    """Draw :func:`check_ble`'s WLS fixes and the beacons (filled: on the walk's level) on the map
    ``ax``, and the RSS against the reference distance with the fitted model on ``bx``."""
    b = arrays
    if "fix_xy_m" in b and np.isfinite(b["fix_xy_m"]).any():
        ax.plot(b["fix_xy_m"][:, 0], b["fix_xy_m"][:, 1], ".", color="tab:red", ms=4,
                label="BLE WLS (return half)")
    s = session
    if s.anchors is not None:
        fl = _walk_floor(s)
        afl = _floors(s.anchors)
        for k in range(len(s.anchors)):
            same = afl[k] == fl
            ax.plot(s.anchors.x_m[k], s.anchors.y_m[k], "^", ms=9,
                    color="tab:green" if same else "tab:olive", mfc="none" if not same else None)
            ax.annotate(f"{s.meta['ble_beacons'][s.anchors.anchor_id[k]]['ble_id']} "
                        f"(L{afl[k]})", (s.anchors.x_m[k], s.anchors.y_m[k]),
                        fontsize=7)
    rg = b.get("ranges")
    if rg is not None and len(rg["t_s"]):
        bx.semilogx(rg["d_m"], rg["rss_dbm"], ".", ms=3, alpha=0.5)
        if "model" in b:
            dd = np.geomspace(max(rg["d_m"].min(), 1.0), rg["d_m"].max(), 50)
            m = b["model"]
            bx.semilogx(dd, m.predict_rss(dd), "k-",
                        label=f"fit outbound: P0={m.p0_dbm_:.1f} dBm, "
                              f"alpha={m.alpha_:.2f}, sigma={m.sigma_db_:.1f} dB")
            bx.legend(fontsize=7)
    bx.set_xlabel("reference distance to beacon (m, 3-D)")
    bx.set_ylabel("BLE RSS (dBm)")
    bx.set_title("BLE RSS vs distance", fontsize=9)
