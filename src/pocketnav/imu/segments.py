"""Re-detection of the pocket within a recording: one placement per walking bout (issue 18).

A phone changes pocket only while the walker is not walking (it has to be taken out and put
back). :func:`pocket_segments` therefore cuts the log into **walking bouts**: runs of swinging
samples (:func:`pocketnav.imu.placement.motion_masks`) separated by more than ``gap_s`` without a
swinging sample (default :data:`POCKET_CHANGE_GAP_S`). Each cut lies in the middle of its gap,
so that the still samples around a bout (a seated posture before or after it) stay with it and
can fix its forward sign. Every segment is run through :func:`pocketnav.imu.pdr.run_imu` on its
own (its own body -> thigh rotation, attitude, gait rhythm) and named by
:func:`pocketnav.imu.pocket.classify_pocket`; consecutive segments with the same label are then
merged (confidence: the walking-time-weighted mean). A segment with too little walking for a
placement is ``"unknown"``.

A single segment is the common case (``sp_sw_har``: the walker sits, walks, turns, walks and sits
down again with the phone in one pocket; turning keeps the thigh swinging).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from pocketnav.errors import InputError
from pocketnav.imu.config import ImuConfig
from pocketnav.imu.handover import POCKET_CHANGE_GAP_S, walking_bout_cuts
from pocketnav.imu.placement import motion_masks
from pocketnav.imu.pocket import UNKNOWN, PocketPlacement
from pocketnav.records import ImuLog

__all__ = ["POCKET_CHANGE_GAP_S", "PocketSegment", "placement_summary", "pocket_segments",
           "walking_bout_cuts"]


@dataclass(frozen=True)
class PocketSegment:
    """One stretch of a recording with one detected pocket.

    Attributes
    ----------
    t_start_s, t_end_s : float
        The stretch (the cuts lie in the middle of the gaps between walking bouts).
    walking_s : float
        Time with the thigh swinging inside it, s.
    pocket : PocketPlacement
    """

    t_start_s: float
    t_end_s: float
    walking_s: float
    pocket: PocketPlacement

    def to_dict(self) -> dict[str, Any]:
        return {"t_start_s": self.t_start_s, "t_end_s": self.t_end_s, "walking_s": self.walking_s,
                **self.pocket.to_dict()}


def pocket_segments(imu: ImuLog, config: ImuConfig = ImuConfig(),
                    gap_s: float = POCKET_CHANGE_GAP_S) -> list[PocketSegment]:
    """The pocket of each walking bout of ``imu``, consecutive equal pockets merged.

    Parameters
    ----------
    imu : ImuLog
    config : ImuConfig
    gap_s : float
        A gap without swinging longer than this starts a new segment.

    Returns
    -------
    list of PocketSegment
        In time order, covering the whole log.
    """
    from pocketnav.imu.pdr import run_imu

    if not gap_s > 0:
        raise InputError(f"pocket_segments: gap_s must be positive, got {gap_s!r}")
    t = np.asarray(imu.t_s, dtype=float)
    _, swinging = motion_masks(imu, config)
    edges = [float(t[0]), *walking_bout_cuts(t, swinging, gap_s), float(t[-1])]
    dt = np.diff(t, append=t[-1])
    raw: list[PocketSegment] = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        last = b == edges[-1]
        sel = (t >= a) & ((t <= b) if last else (t < b))
        walk_s = float(np.sum(dt[sel & swinging]))
        idx = np.flatnonzero(sel)
        sub = imu.take(idx)
        try:
            res = run_imu(sub, (0.0, 0.0, 0.0), config=config)
            pocket = res.pocket if res.pocket is not None else _unknown("no pocket detected")
        except InputError as exc:
            pocket = _unknown(str(exc))
        raw.append(PocketSegment(a, b, walk_s, pocket))
    return _merge(raw)


def _unknown(reason: str) -> PocketPlacement:
    return PocketPlacement(UNKNOWN, 0.0, float("nan"), float("nan"), reason)


def _merge(segs: list[PocketSegment]) -> list[PocketSegment]:
    out: list[PocketSegment] = []
    for s in segs:
        if out and out[-1].pocket.label == s.pocket.label:
            p = out[-1]
            w = p.walking_s + s.walking_s
            conf = ((p.pocket.confidence * p.walking_s + s.pocket.confidence * s.walking_s) / w
                    if w > 0 else min(p.pocket.confidence, s.pocket.confidence))
            keep = p.pocket if p.walking_s >= s.walking_s else s.pocket
            out[-1] = PocketSegment(p.t_start_s, s.t_end_s, w,
                                    PocketPlacement(keep.label, float(conf), keep.back_score,
                                                    keep.inverted_score, keep.reason, keep.cue,
                                                    keep.half_stride_corr))
        else:
            out.append(s)
    return out


def placement_summary(imu: ImuLog | None, config: ImuConfig = ImuConfig()) -> dict[str, Any]:
    """JSON-ready placement of a log for ``pocketnav info``.

    First hand-held or pocket (:func:`pocketnav.imu.carry.detect_carry`, under ``carry``): a
    hand-held log is ``label`` ``"hand"`` with ``confidence`` ``min(1, (h - f) / (h / 2))`` (``f``
    the median turn rate while moving, ``h`` = ``CARRY_HAND_MAX_RADPS``) and no pocket segments.
    Otherwise the pocket of the segment with the most walking (``label``, ``confidence``, ``cue``,
    ...), ``n_segments`` and every segment. A log that cannot be placed (none, or too little
    walking) gives ``label`` ``"unknown"`` and the ``reason``.
    """
    from pocketnav.imu.carry import CARRY_HAND_MAX_RADPS, detect_carry

    if imu is None or len(imu) < 2:
        return {**_unknown("no IMU log").to_dict(), "n_segments": 0, "segments": []}
    carry = detect_carry(imu)
    if carry["placement"] == "hand":
        f = float(carry["feature_radps"])
        conf = float(min(1.0, (CARRY_HAND_MAX_RADPS - f) / (0.5 * CARRY_HAND_MAX_RADPS)))
        return {"label": "hand", "confidence": conf, "cue": "turn rate", "reason": "",
                "carry": carry, "n_segments": 0, "segments": []}
    segs = pocket_segments(imu, config)
    main = max(segs, key=lambda s: s.walking_s)
    return {**main.pocket.to_dict(), "carry": carry, "n_segments": len(segs),
            "segments": [s.to_dict() for s in segs]}
