"""The paper's published figures: the ONLY typed-in numbers of the report, labelled as the paper's.

Source: Correa et al., "Advanced Pedestrian Positioning System to Smartphones and Smartwatches",
Sensors 16(11):1903, 2016, Section 6 (text; the tables themselves were images and are lost), restated
in ``SPEC.md`` "Reported figures". Nothing here is used in any computation: the report prints these
beside the values our run computed.
"""

from __future__ import annotations

PATHS = ("path1", "path2", "path3")

PATH_LENGTH_M = {"path1": 620.0, "path2": 420.0, "path3": 338.0}
"""Walked length of each path, m (Section 6)."""

EKF_SMART_P90_M = {"path1": 2.9, "path2": 4.4, "path3": 6.3}
"""EKF-smart error below this in 90 % of the epochs, m (the only Table 2 cells the text gives)."""

BEST_RMSE_M = 1.4
"""Best RMSE reported (abstract: "an accuracy up to 1.4 m"); the path is not stated."""

IMPROVEMENT_PCT = {
    "wls-smart_vs_wls-phone": {"path1": 30.0, "path2": 23.0, "path3": 37.5},
    "ekf-smart_vs_ekf-phone": {"path1": 35.0, "path2": 19.0, "path3": 22.0},
    "ekf-smart_vs_imu": {"path1": 56.0, "path2": 35.0, "path3": 12.5},
}
"""RMSE improvement percentages quoted in Section 6 ("around ...")."""

GE3_SHARE = {"phone": 0.44, "combined": 0.61}
"""Share of epochs with >= 3 distinct anchors (Figure 4, Section 4)."""

EXTRA_MEASUREMENTS_PCT = {"path1": 35.0, "path2": 25.0, "path3": 28.0}
"""Increase in the number of measurements from the second receiver (Section 6)."""

QUALITATIVE = (
    "EKF-smart is the best method on every path (RMSE and p90).",
    "On Path 3, EKF-phone is worse than IMU alone (fixed Q/R cannot adapt); EKF-smart is not.",
    "Paths 1 and 2 show considerable PDR drift, Path 3 little.",
)
