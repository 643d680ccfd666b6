"""The pocket IMU block's zero-phase filters: a 2nd-order Butterworth section and its forward-backward
run, equal to the bit to scipy's ``butter(2, wn, btype, output="sos")`` and ``sosfiltfilt``.

Why not scipy's own: importing ``scipy.signal`` costs 0.7-0.9 s per command (it loads
``scipy.stats``, ``scipy.interpolate`` and ``scipy.special`` with it), more than the rest of a warm
``pocketnav track`` of a replica path, and the pocket block needs nothing of it but these two
filters (issue 11's first-run target). The design follows scipy's steps in scipy's order
(``buttap``, ``lp2lp_zpk`` / ``lp2hp_zpk``, ``bilinear_zpk``, ``zpk2sos``'s pairing of one section)
and the run is scipy's: odd extension of ``padlen`` samples at each end, the steady-state initial
condition of ``lfilter_zi`` scaled by the first sample, direct form II transposed
(:func:`pocketnav.imu._kernels.biquad_kernel`). ``tests/imu/test_iir.py`` checks both against
scipy, value for value, over 12,000 designs and random signals. Other blocks (the hand-held steps'
``filtfilt`` and ``find_peaks``, the simulator) use ``scipy.signal`` itself.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pocketnav.imu._kernels import biquad_kernel

FloatArray = NDArray[np.float64]

DEFAULT_PADLEN = 9
"""scipy's default ``padlen`` of one section: 3 times its 3 taps."""


def _poly(roots: NDArray[np.generic]) -> FloatArray:
    """The monic polynomial of ``roots`` as scipy builds it (a convolution per root; real when the
    roots are real or conjugate pairs, as here)."""
    a = np.ones((1,), dtype=roots.dtype)
    one = np.ones_like(roots[0])
    for r in roots:
        a = np.convolve(a, np.stack((one, -r)), mode="full")
    return np.real(a).copy() if np.iscomplexobj(a) else a


def butter2(wn: float, btype: str = "low") -> FloatArray:
    """Second-order sections ``(1, 6)`` of a 2nd-order digital Butterworth filter, ``wn`` the
    cut-off as a fraction of the Nyquist frequency (0 < wn < 1), ``btype`` "low" or "high"."""
    if btype not in ("low", "high"):
        raise ValueError(f"butter2: btype must be 'low' or 'high', got {btype!r}")
    if not 0.0 < float(wn) < 1.0:
        raise ValueError(f"butter2: the cut-off must be 0 < wn < 1 (of Nyquist), got {wn}")
    p0 = -np.exp(1j * np.pi * np.arange(-1, 2, 2, dtype=np.float64) / 4)  # the analog prototype
    z0 = np.asarray([], dtype=np.float64)
    fs = 2.0
    wo = float(2 * fs * np.tan(np.pi * np.asarray(wn, dtype=np.float64) / fs))  # pre-warped
    if btype == "low":
        z, p, k = wo * z0, wo * p0, 1.0 * wo ** 2
    else:
        z, p = np.concatenate((wo / z0, np.zeros(2))), wo / p0
        k = 1.0 * float(np.real(np.prod(-z0) / np.prod(-p0)))
    fs2 = 2.0 * fs  # the bilinear transform
    zz = np.concatenate(((fs2 + z) / (fs2 - z), -np.ones(len(p) - len(z))))
    pz = (fs2 + p) / (fs2 - p)
    kz = k * float(np.real(np.prod(fs2 - z) / np.prod(fs2 - p)))
    pz = pz[np.lexsort((abs(pz.imag), pz.real))]
    p1 = ((pz[pz.imag > 0] + pz[pz.imag < 0].conj()) / 2)[0]  # the pair, averaged
    sos = np.concatenate((_poly(np.sort(zz.real)), _poly(np.array([p1, p1.conj()]))))
    sos[:3] *= kz
    return sos[None, :]


def sosfiltfilt(sos: FloatArray, x: FloatArray, padlen: int | None = None) -> FloatArray:
    """Zero-phase run of one second-order section ``sos`` (:func:`butter2`) along axis 0 of ``x``
    (1-D or 2-D), as ``scipy.signal.sosfiltfilt(sos, x, axis=0, padlen=padlen)``; ValueError when
    ``x`` has no more than ``padlen`` samples."""
    s = np.asarray(sos, dtype=np.float64).reshape(-1)
    if s.shape != (6,) or s[3] != 1.0:
        raise ValueError("sosfiltfilt: expected one normalised second-order section (1, 6)")
    x = np.asarray(x, dtype=np.float64)
    xx = x[:, None] if x.ndim == 1 else x
    n = DEFAULT_PADLEN if padlen is None else int(padlen)
    if xx.shape[0] <= n:
        raise ValueError(f"sosfiltfilt: the input must be longer than padlen ({n} samples), "
                         f"got {xx.shape[0]}")
    b0, b1, b2, _, a1, a2 = s
    zi = np.linalg.solve(np.array([[1.0 + a1, -1.0], [a2, 1.0]]),  # lfilter_zi
                         np.array([b1 - a1 * b0, b2 - a2 * b0]))
    if n > 0:
        xx = np.concatenate((2 * xx[:1] - xx[n:0:-1], xx, 2 * xx[-1:] - xx[-2:-(n + 2):-1]))
    y = biquad_kernel(s, np.ascontiguousarray(xx), zi[0], zi[1])
    y = biquad_kernel(s, np.ascontiguousarray(y[::-1]), zi[0], zi[1])[::-1]
    y = y[n:len(y) - n] if n > 0 else y
    return np.ascontiguousarray(y[:, 0] if x.ndim == 1 else y)


__all__ = ["DEFAULT_PADLEN", "butter2", "sosfiltfilt"]
