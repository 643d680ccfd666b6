"""Pairing of phone and watch measurements into cases A/B/C per epoch."""

from __future__ import annotations

import numpy as np
import pytest

from pocketnav.errors import ConfigError
from pocketnav.records import Anchors, WifiScans
from pocketnav.rss import CASE_A, CASE_B, CASE_C, pair_observations

ANCHORS = Anchors(np.array(["a", "b", "c"]), np.array([0.0, 10.0, 0.0]), np.array([0.0, 0.0, 10.0]))


def _scans(rows, device):
    t, sid, aid, rss = zip(*rows, strict=True)
    return WifiScans(np.array(t), np.array(sid), np.array(aid), np.array(rss, float), device)


def test_cases_merge_and_window():
    phone = _scans([(0.1, 0, "a", -50), (0.1, 0, "b", -60), (0.7, 1, "a", -54),   # epoch 0
                    (1.2, 2, "a", -70), (2.9, 3, "c", -80), (2.95, 4, "zz", -40)], "phone")
    watch = _scans([(0.4, 0, "a", -55), (0.5, 0, "c", -65),                        # epoch 0
                    (1.95, 1, "a", -72), (2.0, 2, "c", -81)], "watch")
    obs = pair_observations({"phone": phone, "watch": watch}, ANCHORS, 0.0, 3, window_s=0.5)
    rows = {(int(e), int(a), int(c)): i for i, (e, a, c) in
            enumerate(zip(obs.epoch, obs.anchor, obs.case, strict=True))}
    # epoch 0 anchor a: two phone scans merged (mean -52 at t 0.4), paired with the watch's -55
    i = rows[(0, 0, CASE_A)]
    assert obs.rss_phone_dbm[i] == -52 and obs.rss_watch_dbm[i] == -55 and obs.n_phone[i] == 2
    assert obs.t_s[i] == pytest.approx(0.4)
    assert (0, 1, CASE_B) in rows and (0, 2, CASE_C) in rows
    # epoch 1 anchor a: phone at 1.2, watch at 1.95: 0.75 s > window -> separate B and C
    assert (1, 0, CASE_B) in rows and (1, 0, CASE_C) in rows and (1, 0, CASE_A) not in rows
    # epoch 2 anchor c: 0.9 s apart > window; unknown anchor 'zz' dropped
    assert (2, 2, CASE_B) in rows and (2, 2, CASE_C) in rows
    assert len(obs) == 7
    # a wider window makes epoch 1 / 2 pairs case A
    obs1 = pair_observations({"phone": phone, "watch": watch}, ANCHORS, 0.0, 3, window_s=1.0)
    assert obs1.counts() == {"A": 3, "B": 1, "C": 1}
    assert np.all(np.diff(obs1.epoch) >= 0)
    # without pairing every device keeps its own observation (each A splits into a B and a C)
    obs2 = pair_observations({"phone": phone, "watch": watch}, ANCHORS, 0.0, 3, window_s=1.0,
                             pair=False)
    assert obs2.counts() == {"A": 0, "B": 4, "C": 4}
    i = np.flatnonzero((obs2.epoch == 0) & (obs2.anchor == 0) & (obs2.case == CASE_B))[0]
    assert obs2.rss_phone_dbm[i] == -52 and np.isnan(obs2.rss_watch_dbm[i])


def test_phone_only_and_outside_epochs():
    phone = _scans([(-0.5, 0, "a", -50), (0.5, 1, "a", -51), (5.0, 2, "b", -52)], "phone")
    watch = _scans([(0.6, 0, "a", -53)], "watch")
    obs = pair_observations({"phone": phone, "watch": watch}, ANCHORS, 0.0, 2, devices=("phone",))
    assert obs.counts() == {"A": 0, "B": 1, "C": 0}
    assert np.isnan(obs.rss_watch_dbm).all()
    assert len(pair_observations({}, ANCHORS, 0.0, 2)) == 0
    with pytest.raises(ConfigError):
        pair_observations({"phone": phone}, ANCHORS, 0.0, 2, window_s=-1)
    with pytest.raises(ConfigError):
        pair_observations({"phone": phone}, ANCHORS, 0.0, 2, devices=("tablet",))
