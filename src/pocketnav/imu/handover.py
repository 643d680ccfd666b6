"""A change of pocket inside a recording: where the placement changes, and the attitude handover.

A phone changes pocket only while the walker is not walking, so the log is cut into walking
bouts in the middle of every gap of more than :data:`POCKET_CHANGE_GAP_S` without a swinging
sample (:func:`walking_bout_cuts`), and every bout gets its own body -> thigh rotation
(:func:`pocketnav.imu.placement.estimate_placement` on the bout alone).
:func:`placement_groups` joins consecutive bouts whose rotations agree to within
:data:`CHANGE_ANGLE_DEG`; each group is then one placement for the track
(:func:`pocketnav.imu.pdr.run_imu`), with its own swing-axis sign, lever arm and step thresholds.
A bout with less than :data:`CHANGE_MIN_WALK_S` of walking (handling the phone, a few steps) stays
with the bout before it (the first ones with the first bout that has a placement).

Why geometry and not the pocket labels of :mod:`pocketnav.imu.segments`: on the simulated replica
(one pocket per walk) the labels of a walk's bouts differ (path2: back, unknown, back) because
the screen-normal cue reads a random tilt, while the bouts' rotations agree to within 20.3 deg on
all 64 bouts of the 16 replica walks (4 placements x 4 walks); a change of pocket turns the phone
by ~180 deg (about the thigh axis between front and back, about the swing axis to or from an
inverted pocket). The sign included: a bout whose pitch-sign cue chose the other forward
direction is a change. So a
recording without a change is tracked with one placement as before unless a bout's sign cue
disagrees with its neighbour's; none of the 95 ``sp_sw_har`` executions has a gap that cuts it.

The attitude filter does not depend on the placement: its noise models are isotropic (gyro white
noise ``S_g E E^T``, accelerometer ``sigma^2 I_3``, one bias model for the three axes), so the
placement only chooses the frame ``u`` its Euler angles are written in. What the body does
across a change is one rotation, measured by the gyroscope whatever the frame; :func:`carry_state`
rewrites the filter's state at the last sample before the cut from the old frame ``u`` into the
new one (``C^l_u2 = C^l_u1 M_u1b M_u2b^T``; biases ``b_u2 = M_u2b M_u1b^T b_u1``), its variances
through the Jacobian of that map (the filter returns the diagonal of ``P`` only, so the
cross-covariances start at zero).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from pocketnav.errors import InputError
from pocketnav.imu.config import ImuConfig
from pocketnav.imu.placement import Placement, estimate_placement
from pocketnav.records import FloatArray, ImuLog

POCKET_CHANGE_GAP_S = 5.0
"""Seconds without a swinging sample that may hide a change of pocket (taking the phone out and
putting it in another pocket takes a few seconds)."""

CHANGE_ANGLE_DEG = 60.0
"""Consecutive walking bouts whose body -> thigh rotations differ by more than this
(:func:`rotation_angle_deg`) are in different pockets. Bouts of one pocket
differ by at most 20.3 deg on the replica's 64 bouts; a change to or from an inverted pocket by
~180 deg."""

CHANGE_MIN_WALK_S = 5.0
"""A bout with less walking than this (s of swinging samples) cannot start a new placement: it
stays with the bout before it. Measured: the last bout of oxford_steps
Samsung_Carmelo_Hard_FrontPocket_1 (2.6 s of walking after a stop, accelerometer only) gets a
rotation 104 deg from the rest of that walk's; the bouts of the joined sp_sw_har executions
(``tests/imu/test_pocket_segments.py``) have more than 5 s each."""

def walking_bout_cuts(t_s: np.ndarray, swinging: np.ndarray, gap_s: float) -> list[float]:
    """Cut times (middle of each gap longer than ``gap_s`` between swinging samples)."""
    ts = np.asarray(t_s, dtype=float)[np.asarray(swinging, dtype=bool)]
    if ts.size < 2:
        return []
    d = np.diff(ts)
    k = np.flatnonzero(d > gap_s)
    return [float(0.5 * (ts[i] + ts[i + 1])) for i in k]


def rotation_angle_deg(mat_a: FloatArray, mat_b: FloatArray) -> float:
    """Angle of the rotation ``mat_a mat_b^T``, deg."""
    c = (float(np.trace(mat_a @ mat_b.T)) - 1.0) / 2.0
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


def placement_groups(imu: ImuLog, config: ImuConfig, still: NDArray[np.bool_],
                     swinging: NDArray[np.bool_], gap_s: float = POCKET_CHANGE_GAP_S,
                     change_deg: float = CHANGE_ANGLE_DEG,
                     min_walk_s: float = CHANGE_MIN_WALK_S) -> list[tuple[int, int]]:
    """Sample ranges ``[i0, i1)`` of the log with one placement each, in time order.

    One range (the whole log) unless some walking bout's rotation differs from the previous
    bout's by more than ``change_deg`` (:func:`rotation_angle_deg`). Cheap: one
    :func:`estimate_placement` per bout (no attitude filter), and none when the log has one bout.
    """
    t = np.asarray(imu.t_s, dtype=float)
    cuts = walking_bout_cuts(t, swinging, gap_s)
    if not cuts:
        return [(0, t.size)]
    edges = [0, *(int(np.searchsorted(t, c, side="left")) for c in cuts), t.size]
    bouts: list[tuple[int, int, Placement | None]] = []
    dt = np.diff(t, append=t[-1])
    for i0, i1 in zip(edges[:-1], edges[1:], strict=True):
        pl: Placement | None = None
        if float(np.sum(dt[i0:i1][swinging[i0:i1]])) >= min_walk_s:
            try:
                pl = estimate_placement(imu.take(slice(i0, i1)), config, (still[i0:i1], swinging[i0:i1]))
            except InputError:
                pl = None
        bouts.append((i0, i1, pl))
    groups: list[list[int]] = []  # [i0, i1] per group
    prev: Placement | None = None
    for i0, i1, pl in bouts:
        if pl is None:  # no placement of its own: stays with the group before it
            continue
        if prev is not None and rotation_angle_deg(pl.mat_tb, prev.mat_tb) <= change_deg:
            groups[-1][1] = i1
        else:
            if groups:
                groups[-1][1] = i0
            groups.append([i0, i1])
        prev = pl
    if not groups:
        return [(0, t.size)]
    groups[0][0], groups[-1][1] = 0, t.size
    return [(a, b) for a, b in groups]


def euler_matrix(roll: float, pitch: float, yaw: float) -> FloatArray:
    """``C^l_u = R_z(yaw) R_y(pitch) R_x(roll)`` (the attitude filter's ZYX convention)."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def matrix_euler(c: FloatArray) -> tuple[float, float, float]:
    """Inverse of :func:`euler_matrix` (roll, pitch in [-pi/2, pi/2], yaw)."""
    return (math.atan2(c[2, 1], c[2, 2]), -math.asin(min(1.0, max(-1.0, c[2, 0]))),
            math.atan2(c[1, 0], c[0, 0]))


def carry_state(x_u1: FloatArray, var_u1: FloatArray, mat_u1b: FloatArray,
                mat_u2b: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The attitude filter's state in the frame ``u2`` from its state in ``u1`` (same instant).

    Parameters
    ----------
    x_u1 : (6,) float
        Roll, pitch, (unwrapped) yaw, gyro biases in ``u1``.
    var_u1 : (6,) float
        Their variances (the diagonal of ``P``).
    mat_u1b, mat_u2b : (3, 3) float
        Body -> ``u1`` and body -> ``u2`` rotations.

    Returns
    -------
    x0 : (6,) float
        The state in ``u2``; yaw on the branch nearest the old yaw (so the unwrapped yaw stays
        continuous up to the change of frame).
    P0 : (6, 6) float
        ``J diag(var_att) J^T`` (``J`` the Jacobian of the angle map, central differences) and
        ``M diag(var_bias) M^T`` (``M = mat_u2b mat_u1b^T``).
    """
    x = np.asarray(x_u1, dtype=float)
    m_21 = mat_u2b @ mat_u1b.T  # v_u2 = m_21 v_u1

    def angles(e: FloatArray) -> FloatArray:
        return np.array(matrix_euler(euler_matrix(*e) @ m_21.T))

    e1 = x[:3]
    e2 = angles(e1)
    e2[2] += 2 * math.pi * round((e1[2] - e2[2]) / (2 * math.pi))
    jac = np.empty((3, 3))
    h = 1e-6
    for j in range(3):
        d = np.zeros(3)
        d[j] = h
        diff = angles(e1 + d) - angles(e1 - d)
        jac[:, j] = (diff + math.pi) % (2 * math.pi) - math.pi
    jac /= 2 * h
    var = np.asarray(var_u1, dtype=float)
    p0 = np.zeros((6, 6))
    p0[:3, :3] = jac @ np.diag(var[:3]) @ jac.T
    p0[3:, 3:] = m_21 @ np.diag(var[3:]) @ m_21.T
    p0 = 0.5 * (p0 + p0.T) + 1e-12 * np.eye(6)
    return np.concatenate([e2, m_21 @ x[3:]]), p0
