"""Evaluation of the RSS block on sessions with known positions (the tables of ``docs/rss.md``).

- :func:`ranging_errors`: distance error of each ranging model per observation (GMM cases A/B/C,
  phone path loss, phone-only GMM) against the true distance;
- :func:`fix_errors`: WLS fix error per epoch against the truth (or the landmark reference);
- :func:`replica_results`: calibrate on ``ROOT/calibration`` only and evaluate the three WLS methods
  and the ranging on every other session folder of ``ROOT`` (the simulator's replica layout).

Statistics: RMSE and 90th percentile over the epochs that have a fix, the number of such epochs,
and the RMSE over the epochs where *both* compared methods have a fix (``common``).
"""

from __future__ import annotations

import itertools
import warnings
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pocketnav.calibration import CalibrationConfig, calibrate, labelled_observations
from pocketnav.errors import InputError, PocketnavError
from pocketnav.metrics import error_stats
from pocketnav.model import PositioningModel
from pocketnav.records import Anchors, Trajectory
from pocketnav.reference import best_positions
from pocketnav.rss.fixes import METHODS, WlsConfig, estimate_ranges, wls_fixes
from pocketnav.rss.pairing import CASES
from pocketnav.session import Session, read_session


def _anchors(session: Session) -> Anchors:
    if session.anchors is None:
        raise InputError("session has no anchors table (anchors.csv)", session.path)
    return session.anchors


def fix_errors(track: Trajectory, session: Session) -> NDArray[np.float64]:
    """Horizontal error of each epoch's fix, m (NaN without a fix or a reference)."""
    ref, _ = best_positions(session, track.t_s, "evaluation")
    return np.hypot(track.x_m - ref[:, 0], track.y_m - ref[:, 1])


def nees_stats(track: Trajectory, session: Session) -> dict[str, float | None]:
    """Consistency of the fix covariance: normalised errors ``e^T C^-1 e`` over the fixes.

    For a consistent 2-D covariance they follow chi-square(2): median ``2 ln 2 = 1.386``,
    90 % below 4.605. Returns ``{"nees_median", "nees_frac_below_4.605"}``.
    """
    ref, _ = best_positions(session, track.t_s, "evaluation")
    ok = track.has_fix & np.isfinite(ref[:, 0])
    if not ok.any() or track.cov_m2 is None:
        return {"nees_median": None, "nees_frac_below_4.605": None}
    e = track.xy_m[ok] - ref[ok]
    nees = np.einsum("ni,nij,nj->n", e, np.linalg.inv(track.cov_m2[ok]), e)
    return {"nees_median": float(np.median(nees)),
            "nees_frac_below_4.605": float(np.mean(nees < 4.605))}


def ranging_errors(session: Session, model: PositioningModel,
                   gmm_method: str = "map") -> dict[str, NDArray[np.float64]]:
    """Signed distance errors (estimate - truth), m, per ranging model.

    Keys: ``"A"``, ``"B"``, ``"C"`` (GMM on the phone + watch pairing), ``"pathloss-phone"``
    (phone path-loss inversion on every phone observation), ``"gmm-phone"`` (phone-only GMM on
    the same observations), and ``"B-pathloss"`` (path loss on the case-B observations, for a
    like-for-like comparison with ``"B"``).
    """
    out: dict[str, NDArray[np.float64]] = {}
    lo = labelled_observations(session, ("phone", "watch"), model.rss.window_s, model.rss.epoch_s)
    d, _ = estimate_ranges(lo.obs, _anchors(session), model.rss, "gmm", gmm_method=gmm_method)
    for i, c in enumerate(CASES):
        m = lo.obs.case == i
        out[c] = d[m] - lo.d_m[m]
    m = lo.obs.case == 1
    dp, _ = estimate_ranges(lo.obs.select(m), _anchors(session), model.rss, "pathloss")
    out["B-pathloss"] = dp - lo.d_m[m]
    lp = labelled_observations(session, ("phone",), model.rss.window_s, model.rss.epoch_s)
    dp, _ = estimate_ranges(lp.obs, _anchors(session), model.rss, "pathloss")
    out["pathloss-phone"] = dp - lp.d_m
    dg, _ = estimate_ranges(lp.obs, _anchors(session), model.rss, "gmm", phone_only=True,
                            gmm_method=gmm_method)
    out["gmm-phone"] = dg - lp.d_m
    return out


def session_results(session: Session, model: PositioningModel,
                    config: WlsConfig | None = None) -> dict[str, Any]:
    """Fix statistics of the three WLS methods and ranging statistics on one session."""
    tracks = {m: wls_fixes(session, model, m, config) for m in METHODS}
    errs = {m: fix_errors(t, session) for m, t in tracks.items()}
    n_ep = len(tracks["wls-phone"])
    res: dict[str, Any] = {"epochs": n_ep, "methods": {}, "ranging": {}}
    for m, e in errs.items():
        st = error_stats(e)
        st["epochs_with_fix"] = int(tracks[m].has_fix.sum())
        st["degenerate"] = int(np.sum(tracks[m].extra["degenerate"] > 0))
        st.update(nees_stats(tracks[m], session))
        res["methods"][m] = st
    common = np.isfinite(errs["wls-phone"]) & np.isfinite(errs["wls-smart"])
    res["common"] = {m: error_stats(errs[m][common]) for m in ("wls-phone", "wls-smart")}
    r = ranging_errors(session, model, (config or WlsConfig()).gmm_method)
    res["ranging"] = {k: error_stats(np.abs(v)) for k, v in r.items()}
    res["_errors"] = errs
    res["_ranging"] = r
    return res


def replica_results(root: str | Path, config: CalibrationConfig | None = None,
                    wls_config: WlsConfig | None = None) -> dict[str, Any]:
    """Calibrate on ``root/calibration`` only; evaluate on every other session folder of ``root``.

    Returns
    -------
    dict
        ``{"model": PositioningModel, "paths": {name: session_results(...)}}``; the per-epoch and
        per-observation error arrays are under the private keys ``_errors`` / ``_ranging``.
    """
    root = Path(root)
    cal = read_session(root / "calibration")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = calibrate([cal], config or CalibrationConfig(fit_step_model=False))
    paths = sorted(p for p in root.iterdir() if p.is_dir() and p.name != "calibration"
                   and (p / "meta.json").is_file())
    out: dict[str, Any] = {"model": model, "paths": {}}
    for p in paths:
        out["paths"][p.name] = session_results(read_session(p), model, wls_config)
    return out


def markdown_tables(results: dict[str, Any]) -> str:
    """The WLS and ranging tables of ``docs/rss.md`` as Markdown."""
    def f(v: Any) -> str:
        return "-" if v is None else f"{v:.2f}"

    lines = ["| path | method | RMSE m | p90 m | epochs with fix / epochs | RMSE on common epochs m "
             "| NEES median (1.39) | NEES < 4.6 (0.90) |",
             "|---|---|---|---|---|---|---|---|"]
    for name, r in results["paths"].items():
        for m, st in r["methods"].items():
            com = r["common"].get(m, {}).get("rmse_m")
            lines.append(f"| {name} | {m} | {f(st['rmse_m'])} | {f(st['p90_m'])} | "
                         f"{st['epochs_with_fix']} / {r['epochs']} | {f(com) if m in r['common'] else ''} "
                         f"| {f(st.get('nees_median'))} | {f(st.get('nees_frac_below_4.605'))} |")
    lines += ["", "| path | ranging | n | RMSE m | mean abs m | median abs m | p90 abs m |",
              "|---|---|---|---|---|---|---|"]
    for name, r in results["paths"].items():
        for k, st in r["ranging"].items():
            lines.append(f"| {name} | {k} | {st['n']} | {f(st['rmse_m'])} | {f(st['mean_m'])} | "
                         f"{f(st['median_m'])} | {f(st['p90_m'])} |")
    return "\n".join(lines) + "\n"


PHONE_METHODS = ("wls-phone", "wls-phone-gmm")


def cross_validate(
    sessions: dict[str, Session],
    groups: dict[str, str],
    config: CalibrationConfig | None = None,
    wls_config: WlsConfig | None = None,
    device_of: dict[str, str] | None = None,
) -> tuple[dict[str, dict[str, Any]], dict[str, dict[str, NDArray[np.float64]]]]:
    """Leave-one-group-out evaluation of the phone-only ranging and WLS on real recordings.

    For every group (a walk / circle / track), the models are calibrated on the sessions of all
    the *other* groups and evaluated on this group's sessions: ranging errors of the path-loss
    inversion vs the phone-only GMM on the same observations, and the WLS fixes of
    ``wls-phone`` (path loss) and ``wls-phone-gmm`` against the session's truth.

    Parameters
    ----------
    sessions : dict unit_id -> Session
        Each with anchors, phone RSS and truth.
    groups : dict unit_id -> group
    config, wls_config : optional
    device_of : dict unit_id -> receiver name, optional
        When given, each unit is tested with models calibrated only on the other groups'
        sessions *of the same receiver* (a per-device calibration, as the paper fits one model
        per device); otherwise all other groups' sessions are pooled.

    Returns
    -------
    metrics : dict unit_id -> JSON-ready metrics
    errors : dict unit_id -> {"pathloss", "gmm", "wls-phone", "wls-phone-gmm"} error arrays, m
    """
    cfg = config or CalibrationConfig(fit_step_model=False)
    metrics: dict[str, dict[str, Any]] = {}
    errors: dict[str, dict[str, NDArray[np.float64]]] = {}
    devices = sorted(set(device_of.values())) if device_of else [None]
    for g, dev in itertools.product(sorted(set(groups.values())), devices):
        def same(u: str, dev: str | None = dev) -> bool:
            return dev is None or device_of[u] == dev  # type: ignore[index]

        train_ids = [u for u in sessions if groups[u] != g and same(u)]
        test = [u for u in sessions if groups[u] == g and same(u)]
        if not train_ids or not test:
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = calibrate([sessions[u] for u in train_ids], cfg)
        for u in test:
            s = sessions[u]
            lp = labelled_observations(s, ("phone",), model.rss.window_s, model.rss.epoch_s)
            dp, _ = estimate_ranges(lp.obs, _anchors(s), model.rss, "pathloss")
            dg, _ = estimate_ranges(lp.obs, _anchors(s), model.rss, "gmm", phone_only=True,
                                    gmm_method=(wls_config or WlsConfig()).gmm_method)
            err = {"pathloss": np.abs(dp - lp.d_m), "gmm": np.abs(dg - lp.d_m)}
            m: dict[str, Any] = {"group": g, "trained_on": train_ids,
                                 "ranging": {k: error_stats(v) for k, v in err.items()},
                                 "wls": {}}
            for meth in PHONE_METHODS:
                tr = wls_fixes(s, model, meth, wls_config)
                e = fix_errors(tr, s)
                err[meth] = e
                st = error_stats(e)
                st["epochs_with_fix"] = int(tr.has_fix.sum())
                st["epochs"] = len(tr)
                m["wls"][meth] = st
            m["pathloss"] = {dev: {k: v for k, v in pl.items() if k != "ranging"}
                             for dev, pl in model.fit_stats.get("pathloss", {}).items()}
            metrics[u] = m
            errors[u] = err
    return metrics, errors


def pooled_summary(errors: dict[str, dict[str, NDArray[np.float64]]]) -> dict[str, Any]:
    """Error statistics pooled over units, per key (ranging models and WLS methods)."""
    keys = sorted({k for e in errors.values() for k in e})
    return {k: error_stats(np.concatenate([e[k] for e in errors.values() if k in e]))
            for k in keys}


def feature_by_groups(
    sessions: dict[str, Session],
    groups: dict[str, str],
    config: CalibrationConfig | None = None,
) -> tuple[str, dict[str, dict[str, float]]]:
    """Distance feature of the phone-only GMM by leave-one-group-out cross-validation.

    The folds are the groups (walks / circles / tracks), the criterion that of
    :func:`pocketnav.rss.select_feature` (held-out ``-ln p(d | rss)``).
    """
    from pocketnav.rss.gmm import select_feature

    cfg = config or CalibrationConfig(fit_step_model=False)
    rss, d, fold = [], [], []
    names = sorted(set(groups.values()))
    for u, s in sessions.items():
        lp = labelled_observations(s, ("phone",), cfg.window_s, cfg.epoch_s)
        rss.append(lp.obs.rss_phone_dbm)
        d.append(lp.d_m)
        fold.append(np.full(len(lp.d_m), names.index(groups[u])))
    r = np.concatenate(rss)
    k = cfg.gmm_components
    if k is None and r.size < cfg.gmm_bic_min_count:
        k = 1
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return select_feature(r, np.concatenate(d), np.concatenate(fold), method=cfg.gmm_method,
                              n_components=k, max_components=cfg.gmm_max_components,
                              random_state=cfg.random_state, min_distance_m=cfg.min_distance_m)


def unit_figure(result: dict[str, Any], out_path: str | Path, title: str) -> Path:
    """Per-unit bars of a :func:`cross_validate`-style ``validate`` result: ranging RMSE (path loss
    vs GMM) and WLS RMSE / p90 (``wls-phone`` vs ``wls-phone-gmm``). Returns the PNG path."""
    import matplotlib.pyplot as plt

    units = {k: u for k, u in result["units"].items() if "error" not in u}  # errors: no bars
    names = list(units)
    x = np.arange(len(names))
    fig, axs = plt.subplots(2, 1, figsize=(max(6.0, 0.45 * len(names) + 2), 6.5), sharex=True)
    for off, key, lab in ((-0.2, "pathloss", "path loss"), (0.2, "gmm", "GMM (phone only)")):
        axs[0].bar(x + off, [units[u]["ranging"][key]["rmse_m"] or np.nan for u in names], 0.4,
                   label=lab)
    axs[0].set_ylabel("ranging RMSE, m")
    for off, m in ((-0.2, "wls-phone"), (0.2, "wls-phone-gmm")):
        axs[1].bar(x + off, [units[u]["wls"][m]["rmse_m"] or np.nan for u in names], 0.4,
                   label=f"{m} RMSE")
        axs[1].plot(x + off, [units[u]["wls"][m]["p90_m"] or np.nan for u in names], "k_",
                    markersize=10)
    axs[1].set_ylabel("WLS error, m (bar RMSE, tick p90)")
    axs[1].set_xticks(x, names, rotation=60, ha="right", fontsize=7)
    for ax in axs:
        ax.grid(alpha=0.3, axis="y")
        ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_path, dpi=100)
    plt.close(fig)
    return out_path


def load_isolated(infos: list[Any], key: str, load_one: Any) -> tuple[dict[str, Any], dict[str, Any]]:
    """Load each unit of a dataset on its own: ``({id: session}, {id: {"error": ...}})``, so one
    unit that cannot be read (a file in an unexpected layout) is an error entry naming its file and
    the rest of the dataset is still checked."""
    sessions: dict[str, Any] = {}
    failed: dict[str, Any] = {}
    for info in infos:
        uid = getattr(info, key)
        try:
            sessions[uid] = load_one(info)
        except PocketnavError as exc:
            failed[uid] = {"error": str(exc)}
    return sessions, failed
