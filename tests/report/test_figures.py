"""pocketnav.report.figures: what is drawn (the lines' data, labels, the number of tracks), checked
on the Figure objects against values computed here, not only that a PNG is written."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("matplotlib")

import matplotlib.pyplot as plt  # noqa: E402

from pocketnav.records import Landmarks, Trajectory  # noqa: E402
from pocketnav.report import figures  # noqa: E402

from helpers import small_session  # noqa: E402

TRACK_LABELS = {"IMU", "WLS-phone", "EKF-phone", "WLS-smart", "EKF-smart"}


@pytest.fixture(autouse=True)
def _close():
    yield
    plt.close("all")


def _line(ax, label):
    (ln,) = [ln for ln in ax.get_lines() if ln.get_label() == label]
    return ln


def _tracks():
    t = np.arange(10.0)
    return {nm: Trajectory(t, t * (k + 1), -t + k, nm)
            for k, nm in enumerate(("imu", "wls-phone", "ekf-phone", "wls-smart", "ekf-smart"))}


def test_fig_tracks_draws_each_panels_tracks_with_their_data():
    s = small_session(duration_s=3.0)
    t = np.arange(5.0)
    s = dataclasses.replace(s, truth=Trajectory(t, 2 * t, t * 0 + 1, "truth", heading_rad=t * 0))
    tracks = _tracks()
    fig = figures.fig_tracks(s, tracks, title="path1")
    ax0, ax1 = fig.axes
    panels = {ax0: ("IMU", "WLS-phone", "EKF-phone"), ax1: ("IMU", "WLS-smart", "EKF-smart")}
    name_of = {v: k for k, v in figures.LABEL.items()}
    for ax, want in panels.items():
        drawn = [ln.get_label() for ln in ax.get_lines() if ln.get_label() in TRACK_LABELS]
        assert sorted(drawn) == sorted(want)  # three tracks per panel, the right three
        for lab in want:
            ln, tr = _line(ax, lab), tracks[name_of[lab]]
            np.testing.assert_array_equal(ln.get_xdata(), tr.x_m)
            np.testing.assert_array_equal(ln.get_ydata(), tr.y_m)
        a = _line(ax, "anchors")
        np.testing.assert_array_equal(a.get_xdata(), s.anchors.x_m)
        np.testing.assert_array_equal(a.get_ydata(), s.anchors.y_m)
        assert len(ax.texts) == len(s.anchors)  # one id annotation per anchor
        assert [tx.get_text() for tx in ax.texts] == s.anchors.anchor_id.tolist()
        np.testing.assert_array_equal(_line(ax, "truth").get_xdata(), 2 * t)
        ref = _line(ax, "reference (landmarks)")
        np.testing.assert_array_equal(ref.get_xdata(), s.landmarks.x_m)
        np.testing.assert_array_equal(ref.get_ydata(), s.landmarks.y_m)
        assert ax.get_xlabel() == "x (m, east)"
        assert sorted(t_.get_text() for t_ in ax.get_legend().get_texts()) == sorted(
            ["anchors", "truth", "reference (landmarks)", *want])
    assert ax0.get_ylabel() == "y (m, north)"
    assert ax0.get_title() == "path1 — phone only" and ax1.get_title() == "path1 — phone + watch"


def test_fig_tracks_draws_only_the_tracks_given_and_the_floor():
    s = small_session(duration_s=3.0)
    floor = {"outline": [[0, 0], [50, 0], [50, 30]], "walls": [((1, 1), (2, 2))]}
    fig = figures.fig_tracks(s, {"ekf-smart": _tracks()["ekf-smart"]}, floor=floor)
    ax0, ax1 = fig.axes
    assert not [ln for ln in ax0.get_lines() if ln.get_label() in TRACK_LABELS]
    assert [ln.get_label() for ln in ax1.get_lines() if ln.get_label() in TRACK_LABELS] == ["EKF-smart"]
    closed = [ln for ln in ax0.get_lines() if len(ln.get_xdata()) == 4]
    assert closed and list(closed[0].get_xdata()) == [0, 50, 50, 0]  # the outline is closed
    assert "truth" not in [ln.get_label() for ln in ax0.get_lines()]


def test_method_errors_inside_the_landmark_span_only():
    lm = Landmarks([0.0, 10.0], [0.0, 10.0], [0.0, 0.0])
    s = dataclasses.replace(small_session(duration_s=3.0), landmarks=lm)
    t = np.array([-1.0, 0.0, 2.5, 5.0, 7.0, 10.0, 11.0])
    y = np.array([0.0, 1.0, 2.0, np.nan, 3.0, 4.0, 0.0])
    e = figures.method_errors(s, {"x": Trajectory(t, t.copy(), y, "x")})
    # reference (t, 0) between the presses; the NaN fix and the epochs outside are left out
    np.testing.assert_array_equal(e["x"], [1.0, 2.0, 3.0, 4.0])
    assert figures.method_errors(dataclasses.replace(s, landmarks=None), {}) == {}


def test_fig_cdf_lines_are_the_empirical_cdfs():
    errors = {"wls-phone": np.array([3.0, 1.0, 2.0, np.nan]), "ekf-smart": np.array([0.5, 4.0])}
    fig = figures.fig_cdf(errors, title="path2", paper_p90_m=3.7)
    (ax,) = fig.axes
    ph, sm = _line(ax, "WLS-phone"), _line(ax, "EKF-smart")
    np.testing.assert_array_equal(ph.get_xdata(), [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(ph.get_ydata(), [1 / 3, 2 / 3, 1.0])
    np.testing.assert_array_equal(sm.get_xdata(), [0.5, 4.0])
    np.testing.assert_array_equal(sm.get_ydata(), [0.5, 1.0])
    assert ph.get_drawstyle() == "steps-post" and ph.get_linestyle() == ":"
    assert sm.get_linestyle() == "-"
    paper = _line(ax, "paper EKF-smart p90 (3.7 m)")
    assert list(paper.get_xdata()) == [3.7] and list(paper.get_ydata()) == [0.9]
    assert any(list(ln.get_ydata()) == [0.9, 0.9] for ln in ax.get_lines())  # the p90 guide
    assert ax.get_xlabel() == "error (m) vs landmark reference" and ax.get_ylabel() == "CDF"
    assert ax.get_ylim() == (0.0, 1.01) and ax.get_title() == "path2"
    n_methods = len([ln for ln in ax.get_lines() if ln.get_label() in TRACK_LABELS])
    assert n_methods == 2


def test_fig_anchor_hist_bars_are_the_pooled_shares():
    stats = [{"phone_hist": [1, 2, 3, 4], "combined_hist": [0, 0, 1, 5]},
             {"phone_hist": [0, 1], "combined_hist": [2, 0, 0, 1]}]
    fig = figures.fig_anchor_hist(stats, title="fig4",
                                  paper_ge3={"phone": 0.26, "combined": 0.72})
    (ax,) = fig.axes
    phone, both = ax.containers
    # pooled by hand: phone [1, 3, 3, 4] / 11, phone + watch [2, 0, 1, 6] / 9
    np.testing.assert_allclose([b.get_height() for b in phone], np.array([1, 3, 3, 4]) / 11)
    np.testing.assert_allclose([b.get_height() for b in both], np.array([2, 0, 1, 6]) / 9)
    np.testing.assert_allclose([b.get_x() + b.get_width() / 2 for b in phone], np.arange(4) - 0.2)
    np.testing.assert_allclose([b.get_x() + b.get_width() / 2 for b in both], np.arange(4) + 0.2)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["phone (>=3: 36 %)", "phone + watch (>=3: 67 %)"]  # 4/11, 6/9
    assert [t.get_text() for t in ax.texts] == ["paper: >=3 in 26 % (phone), 72 % (phone + watch)"]
    assert ax.get_xlabel() == "distinct anchors heard in a 1 s epoch"
    assert ax.get_ylabel() == "share of epochs" and list(ax.get_xticks()) == [0, 1, 2, 3]


def test_fig_tracks_shows_the_best_method_beyond_the_paper_and_keeps_legends_off_the_floor():
    """Issue 16 (item 7): the track figures showed only the paper's five methods, the anchor ids
    were 6 pt and the legend ('best' placement) covered the floor."""
    s = small_session(duration_s=3.0)
    tracks = _tracks()
    t = np.arange(10.0)
    tracks["ekf-smart-pl-tc"] = Trajectory(t, t + 0.5, t * 0, "ekf-smart-pl-tc")
    tracks["ekf-smart-pl-tc-rts"] = Trajectory(t, t + 0.25, t * 0, "ekf-smart-pl-tc-rts")
    floor = {"outline": [[0, -12], [60, -12], [60, 40], [0, 40]], "walls": [[[0, 10], [30, 10]]]}
    fig = figures.fig_tracks(s, tracks, title="walk", floor=floor)
    assert len(fig.axes) == 3
    ax2 = fig.axes[2]
    assert ax2.get_title() == "walk — best beyond the paper"
    drawn = {ln.get_label(): ln for ln in ax2.get_lines()}
    for nm in ("ekf-smart-pl-tc", "ekf-smart-pl-tc-rts"):
        np.testing.assert_array_equal(drawn[nm].get_xdata(), tracks[nm].x_m)
    assert drawn["ekf-smart-pl-tc"].get_color() != drawn["ekf-smart-pl-tc-rts"].get_color()
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes:
        # every panel draws the outline (closed) and the wall
        xs = [list(ln.get_xdata()) for ln in ax.get_lines()]
        assert [0, 60, 60, 0, 0] in xs and [0, 30] in xs
        leg = ax.get_legend().get_window_extent(renderer)
        box = ax.get_window_extent(renderer)
        assert leg.y1 <= box.y0 + 1  # the legend is below the axes, not over the building
        assert min(tx.get_fontsize() for tx in ax.get_legend().get_texts()) >= figures.FONT_PT
        assert all(tx.get_fontsize() >= 8 for tx in ax.texts)  # anchor ids readable
    # the legends stay inside the figure (not cut off)
    fb = fig.bbox
    for ax in fig.axes:
        leg = ax.get_legend().get_window_extent(renderer)
        assert leg.y0 >= fb.y0 - 1 and leg.x0 >= fb.x0 - 1 and leg.x1 <= fb.x1 + 1
