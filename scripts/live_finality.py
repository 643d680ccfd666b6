"""How long after its time a live estimate stops changing (issue 14): the bounded lag, measured.

A GetSensorData logfile is streamed into :class:`pocketnav.live.Tracker` in ``batch_s`` batches
(the service's pattern); after every batch the venue track's events (steps and fixes) are kept,
and at the end compared, event by event (by index: the same step or fix), with the finished
track, which is the batch track. For every event this finds the stream time after which its
position stayed within ``tol_m`` of the final one (its lag: that time minus the event's time),
and how far the time stamp of an event more than 5 s old moved until the end (the reader's clock offset is the median over
all ACCE lines received, so every IMU time moves when it moves).

    PYTHONPATH=src python scripts/live_finality.py [LOGFILE] [--batch-s 1] [--out F.json]
    PYTHONPATH=src python scripts/live_finality.py --replica [--method ekf-smart] [--seed 0]

``--replica`` does the same for a model session: the paper replica (``pocketnav.sim``, its
calibration walk and path 2) streamed as typed records in 5 s batches, every 1 s epoch of
every run against the finished track, plus how far the IMU block's whole-walk estimates
(placement, lever arm, swing amplitude) of the first half differ from the whole walk's.

Prints one JSON document: the version, the inputs and their SHA-256, the lag quantiles, the
largest time revision, and the clock offset at the first and the last batch.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
DEFAULT = "IPIN2023_T3_TrainingTrial51_repetition02.txt"


def measure(log: Path, venue_file: Path, batch_s: float = 1.0, tol_m: float = 1e-9
            ) -> dict[str, Any]:
    from pocketnav import __version__
    from pocketnav.csvio import file_sha256
    from pocketnav.live import Tracker
    from pocketnav.service.replay import logfile_batches
    from pocketnav.venue.io import site
    from pocketnav.venue.model import Venue

    venue = Venue.load(venue_file)
    _, locs, _ = site([log])
    tr = Tracker(venue, "fused", ble_locations=locs)
    snaps: list[tuple[float, np.ndarray, np.ndarray, float, float]] = []
    for _, text in logfile_batches(log, batch_s):
        tr.feed_lines(text)
        if tr.status == "tracking" and tr.t_last_s is not None:
            ev = tr.events()  # incremental: the final events, then the provisional tail
            assert tr._inc is not None and tr._inc.offset_s is not None
            snaps.append((tr.t_last_s, ev["t_s"].copy(), ev["xy_m"].copy(), tr._inc.offset_s,
                          float(ev["final_until_s"])))
    tr.finish()
    walk, ev = tr._result
    t_fin, xy_fin = ev["t_s"], ev["xy_m"]
    last_bad = np.full(len(t_fin), -np.inf)  # the last stream time at which it was not final
    dt_max = 0.0
    broken = 0  # events stated final (t <= final_until_s) that were not
    for t_last, t, xy, _, until in snaps:
        n = min(len(t), len(t_fin))
        far = np.hypot(*(xy[:n] - xy_fin[:n]).T) > tol_m
        broken += int(np.sum(far & (t[:n] <= until)))
        last_bad[:n][far] = t_last
        last_bad[n:][t_fin[n:] <= t_last] = t_last  # due but not there yet
        old = np.flatnonzero(t_fin[:n] <= t_last - 5.0)  # the same event for sure
        if len(old):
            dt_max = max(dt_max, float(np.abs(t[old] - t_fin[old]).max()))
    lag = np.maximum(last_bad - t_fin, 0.0)
    lag[~np.isfinite(last_bad)] = 0.0
    q = np.percentile(lag, [50, 90, 99, 100]).tolist()
    return {"pocketnav": __version__, "method": "fused", "batch_s": batch_s, "tol_m": tol_m,
            "inputs": {"logfile": log.name, "logfile_sha256": file_sha256(log),
                       "venue_sha256": file_sha256(venue_file)},
            "events": len(t_fin), "batches_with_a_track": len(snaps),
            "lag_s": dict(zip(["p50", "p90", "p99", "max"], q, strict=True)),
            "events_revised_after_5s": int(np.sum(lag > 5.0)),
            "stated_final_but_revised": broken,
            "time_revision_max_s": dt_max,
            "clock_offset_s": {"first": snaps[0][3] if snaps else None,
                               "final": float(walk.session.meta["source"]["clock"]["offset_s"])}}


def measure_model(folder: Path, method: str = "ekf-smart", batch_s: float = 5.0,
                  tol_m: float = 1e-9) -> dict[str, Any]:
    """:func:`measure` for a simulated replica folder (``calibration``, ``path2``)."""
    from pocketnav import __version__
    from pocketnav.calibration import calibrate
    from pocketnav.imu.pdr import run_imu
    from pocketnav.live import Tracker, records_of_session
    from pocketnav.records import ImuLog
    from pocketnav.session import read_session

    model = calibrate([read_session(folder / "calibration")])
    s = read_session(folder / "path2")
    recs = json.loads(json.dumps(records_of_session(s)))
    tr = Tracker(model, method, anchors=s.anchors, meta={"start_pose": s.meta["start_pose"]})
    snaps: list[tuple[float, np.ndarray]] = []
    t_next, chunk = recs[0]["t_s"] + batch_s, []
    for r in recs + [None]:
        if r is None or r["t_s"] >= t_next:
            tr.feed(chunk)
            chunk, t_next = [], t_next + batch_s
            if tr._result is not None and tr.t_last_s is not None:
                snaps.append((tr.t_last_s, tr._result.xy_m.copy()))
        if r is not None:
            chunk.append(r)
    tr.finish()
    t_fin, xy_fin = tr._result.t_s, tr._result.xy_m
    last_bad = np.full(len(t_fin), -np.inf)
    dev = 0.0
    for t_last, xy in snaps:
        n = min(len(xy), len(xy_fin))
        d = np.hypot(*(xy[:n] - xy_fin[:n]).T)
        last_bad[:n][~(d <= tol_m)] = t_last
        dev = max(dev, float(np.nanmax(d)) if n else 0.0)
    lag = np.maximum(last_bad - t_fin, 0.0)
    lag[~np.isfinite(last_bad)] = 0.0
    imu = s.imu
    assert imu is not None and imu.gyr_b_radps is not None
    sp = s.start_pose
    assert sp is not None
    half = len(imu) // 2
    a = run_imu(imu, sp)
    b = run_imu(ImuLog(imu.t_s[:half], imu.acc_b_mps2[:half], imu.gyr_b_radps[:half],
                       imu.device), sp)
    assert a.rhythm is not None and b.rhythm is not None
    return {"pocketnav": __version__, "method": method, "batch_s": batch_s, "tol_m": tol_m,
            "inputs": {"replica": "pocketnav.sim REPLICA (its own seed), calibration + path2"},
            "epochs": len(t_fin), "batches_with_a_track": len(snaps),
            "lag_s": dict(zip(["p50", "p90", "p99", "max"],
                              np.percentile(lag, [50, 90, 99, 100]).tolist(), strict=True)),
            "largest_revision_m": dev,
            "first_half_vs_whole_walk": {
                "placement_matrix_max_abs_diff": float(np.abs(a.placement.mat_tb
                                                              - b.placement.mat_tb).max()),
                "lever_arm_diff_m": float(np.abs(a.lever_arm_t_m - b.lever_arm_t_m).max()),
                "swing_amplitude_deg": [float(np.degrees(b.rhythm.swing_amplitude_rad)),
                                        float(np.degrees(a.rhythm.swing_amplitude_rad))]}}


def main(argv: list[str] | None = None) -> int:
    import load_test

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("logfile", nargs="?", type=Path)
    ap.add_argument("--batch-s", type=float, default=1.0)
    ap.add_argument("--venue", type=Path)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--replica", action="store_true")
    ap.add_argument("--method", default="ekf-smart")
    a = ap.parse_args(argv)
    if a.replica:
        from pocketnav.sim import REPLICA, load_scenario, simulate

        with tempfile.TemporaryDirectory() as d:
            simulate(load_scenario(REPLICA), Path(d))
            res = measure_model(Path(d), a.method)
        return _emit(res, a.out)
    log = a.logfile or load_test.ROOT / "logfiles" / DEFAULT
    if not log.is_file():
        print(f"no logfile {log}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as d:
        venue = a.venue or load_test.build_venue(Path(d))
        res = measure(log, venue, a.batch_s)
    return _emit(res, a.out)


def _emit(res: dict[str, Any], out: Path | None) -> int:
    text = json.dumps(res, indent=2)
    print(text)
    if out:
        from pocketnav.csvio import atomic_write_text

        atomic_write_text(out, text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
