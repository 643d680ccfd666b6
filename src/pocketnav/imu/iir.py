"""The second-order Butterworth filters of the IMU block without importing :mod:`scipy.signal`.

``import scipy.signal`` costs about a second per command (it imports ``scipy.stats``,
``scipy.interpolate`` and ``scipy.ndimage`` and rewrites hundreds of docstrings), most of a warm
``pocketnav track``; the IMU block uses two of its functions: ``butter(2, wn, btype,
output="sos")`` and ``sosfiltfilt``. :func:`butter2` and :func:`sosfiltfilt` are those two for
our cases (order 2, low- or high-pass; odd padding along one axis), written as the same NumPy
operations in the same order as SciPy 1.17's, so that the results are the same to the bit
(``tests/imu/test_iir.py`` compares them with SciPy's on random filters and signals).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pocketnav.imu._kernels import sosfilt_kernel

FloatArray = NDArray[np.float64]


def _poly(zeros: NDArray) -> NDArray:  # type: ignore[type-arg]
    """SciPy's ``_polyutils.poly``: the monic polynomial of ``zeros`` (real when they are
    conjugate pairs)."""
    a = np.ones((1,), dtype=zeros.dtype)
    one = np.ones_like(zeros[0])
    for zero in zeros:
        a = np.convolve(a, np.stack((one, -zero)), mode="full")
    if np.iscomplexobj(a):
        roots = np.asarray(zeros, dtype=np.complex128)
        if np.all(np.sort(np.imag(roots)) == np.sort(np.imag(np.conj(roots)))):
            a = np.asarray(np.real(a), copy=True)
    return a


def butter2(wn: float, btype: str = "low") -> FloatArray:
    """``scipy.signal.butter(2, wn, btype, output="sos")``: the 2nd-order digital Butterworth
    low-pass (``btype="low"``) or high-pass (``"high"``) with the cut-off ``wn`` (a fraction of
    the Nyquist frequency, ``0 < wn < 1``), as one second-order section (1, 6)."""
    if btype not in ("low", "high"):
        raise ValueError(f"btype must be 'low' or 'high', not {btype!r}")
    w = np.asarray(wn, dtype=np.float64)
    if not (0.0 < float(w) < 1.0):
        raise ValueError("Digital filter critical frequencies must be 0 < Wn < 1")
    # buttap(2): no zeros, poles -exp(i pi m / 4) for m = -1, 1, gain 1
    z = np.asarray([], dtype=np.float64)
    m = np.arange(-1, 2, 2, dtype=np.float64)
    p = -np.exp(1j * np.pi * m / (2 * 2))
    k = 1.0
    fs = 2.0
    wo = float(2 * fs * np.tan(np.pi * w / fs))  # pre-warped
    if btype == "low":  # lp2lp_zpk
        z, p, k = wo * z, wo * p, k * wo ** 2
    else:  # lp2hp_zpk
        k = k * np.real(np.prod(-z) / np.prod(-p))
        z = np.concatenate((wo / z, np.zeros(2)))
        p = wo / p
    # bilinear_zpk
    degree = p.shape[0] - z.shape[0]
    fs2 = 2.0 * fs
    z_z = np.concatenate(((fs2 + z) / (fs2 - z), -np.ones(degree)))
    p_z = (fs2 + p) / (fs2 - p)
    k_z = k * np.real(np.prod(fs2 - z) / np.prod(fs2 - p))
    # zpk2sos: one section; _cplxreal's conjugate pole (the mean of the pair), paired with itself
    zp = p_z[p_z.imag > 0]
    zn = p_z[p_z.imag < 0]
    p1 = ((zp + zn.conj()) / 2)[0]
    b = np.multiply(np.atleast_1d(np.asarray(1, dtype=np.float64)), _poly(np.asarray(z_z)))
    a = _poly(np.asarray([p1, p1.conj()]))
    sos = np.zeros((1, 6))
    sos[0, 0:3] = b
    sos[0, 3:6] = a
    sos[0][:3] *= np.asarray(k_z).real
    return sos


def _lfilter_zi(b: FloatArray, a: FloatArray) -> FloatArray:
    """SciPy's ``lfilter_zi`` for one section (``a[0] = 1``): the steady state of a unit step."""
    n = max(a.shape[0], b.shape[0])
    companion = np.zeros((n - 1, n - 1), dtype=a.dtype)
    companion[0] = -a[1:] / (1.0 * a[0])
    companion[list(range(1, n - 1)), list(range(0, n - 2))] = 1
    i_minus_a = np.eye(n - 1) - companion.T
    rhs = b[1:] - a[1:] * b[0]
    return np.linalg.solve(i_minus_a, rhs)


def _sosfilt(sos: FloatArray, x: FloatArray, zi: FloatArray) -> FloatArray:
    """``scipy.signal.sosfilt(sos, x, axis=0, zi=zi)[0]`` (``zi``: (n_sections, 2, ...))."""
    n_sections = sos.shape[0]
    xm = np.moveaxis(x, 0, -1)
    zm = np.moveaxis(zi, (0, 1), (-2, -1))
    x_shape = xm.shape
    xx = np.array(np.reshape(xm, (-1, xm.shape[-1])), np.float64, order="C")
    zz = np.array(np.reshape(zm, (-1, n_sections, 2)), np.float64, order="C")
    sosfilt_kernel(np.ascontiguousarray(sos), xx, zz)
    return np.moveaxis(xx.reshape(x_shape), -1, 0)


def sosfiltfilt(sos: FloatArray, x: FloatArray, padlen: int | None = None) -> FloatArray:
    """``scipy.signal.sosfiltfilt(sos, x, axis=0, padlen=padlen)`` (odd padding): the zero-phase
    forward-backward filter of ``x`` along axis 0."""
    sos = np.asarray(sos, dtype=np.float64)
    x = np.asarray(x)
    n_sections = sos.shape[0]
    ntaps = 2 * n_sections + 1
    ntaps -= min((sos[:, 2] == 0).sum(), (sos[:, 5] == 0).sum())
    edge = ntaps * 3 if padlen is None else padlen
    if x.shape[0] <= edge:
        raise ValueError(f"The length of the input vector x must be greater than padlen, "
                         f"which is {edge}.")
    if edge > 0:  # odd_ext
        ext = np.concatenate((2 * x[0:1] - x[edge:0:-1], x, 2 * x[-1:] - x[-2:-(edge + 2):-1]),
                             axis=0)
    else:
        ext = x
    zi = np.empty((n_sections, 2), dtype=sos.dtype)
    scale = 1.0
    for s in range(n_sections):
        b = sos[s, :3]
        a = sos[s, 3:]
        zi[s, ...] = scale * _lfilter_zi(b, a)
        scale *= np.sum(b) / np.sum(a)
    zi = zi.reshape([n_sections, 2] + [1] * (x.ndim - 1))
    y = _sosfilt(sos, ext, zi * ext[0:1])
    y = _sosfilt(sos, y[::-1], zi * y[-1:])[::-1]
    if edge > 0:
        y = y[edge:-edge]
    return y
