"""The paper's EKF written on filterpy's ``ExtendedKalmanFilter``: the reference our compiled EKF
is checked against (tests) and timed against (benchmarks). filterpy is a development dependency
(the ``dev`` extra) and is imported only when a reference filter is built.

Same model as :mod:`pocketnav.fusion.ekf`: polar constant velocity, ``Q = diag(q_per_s) * T``,
measurement rows selected by the mask, heading residual and state heading wrapped.

Independence from the code under test (issue 20). The prediction, the Kalman gain, the covariance
update and the innovation are filterpy's; the model (``f``, ``F``, ``Q``, ``h``, ``H``, ``R``) is
written here from the module docstrings of :mod:`pocketnav.fusion.ekf`, :mod:`~pocketnav.fusion.ekf_hb`
and :mod:`~pocketnav.fusion.ekf_tc`, not imported from :mod:`pocketnav.fusion._kernels`. The
tightly-coupled filter's per-range decisions are written from ``ekf_tc``'s documented equations in
a different form than the compiled ``_kernels.update_ranges`` / ``gate_huber``:

- order ``"nearest"``: Python's ``sorted`` of the range indices by measured ``d_i`` (stable, like the
  documented "by increasing measured d_i", ties in observation order), not ``np.argsort``;
- gate: the 1-dof chi-square test as an acceptance interval on the innovation, reject when
  ``|y_i| > sqrt(gate_chi2 * S_i)`` (``S_i`` from filterpy's ``P`` and this module's ``H_i``), not
  the NIS ``y^2 / S > gate_chi2``;
- Huber: the documented IRLS weight ``w = min(1, huber_c / |nu_i|)`` and ``R_i / w``, not the
  code's ``R sqrt(nu2) / huber_c`` branch.

Still shared with the code under test, on purpose: :func:`pocketnav.frames.wrap_angle` (the
project's one definition of the (-pi, pi] convention, which both must follow), the configuration
dataclasses :class:`~pocketnav.fusion.config.EkfConfig` / ``TcEkfConfig`` (the inputs and their
defaults) and the documented update order (PDR rows, then the ranges, each re-linearised).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pocketnav.frames import wrap_angle
from pocketnav.fusion.config import EkfConfig, TcEkfConfig


class FilterpyPolarEkf:
    """filterpy's ExtendedKalmanFilter with the paper's 4-state model plugged in."""

    dim_x = 4
    angle_states: tuple[int, ...] = (3,)

    def __init__(self, x0: ArrayLike, P0: ArrayLike, cfg: EkfConfig):
        from filterpy.kalman import ExtendedKalmanFilter

        n = self.dim_x

        class _Ekf(ExtendedKalmanFilter):  # type: ignore[misc]
            T = 1.0
            x: Any

            def predict_x(self, u: Any = 0) -> None:
                x = np.asarray(self.x)
                nxt = x.copy()
                nxt[0, 0] = x[0, 0] + self.T * x[2, 0] * np.cos(x[3, 0])
                nxt[1, 0] = x[1, 0] + self.T * x[2, 0] * np.sin(x[3, 0])
                self.x = nxt

        self.f = _Ekf(dim_x=n, dim_z=4)
        self.f.x = np.asarray(x0, float).reshape(n, 1).copy()
        self.f.P = np.asarray(P0, float).copy()
        self.q = self.process_noise_per_s(cfg)

    @staticmethod
    def process_noise_per_s(cfg: EkfConfig) -> NDArray[np.float64]:
        return np.asarray(cfg.q_per_s, float)

    def measurement_matrix(self, idx: NDArray[np.int64]) -> NDArray[np.float64]:
        return np.eye(self.dim_x)[idx]

    def predict(self, T: float) -> None:
        f = self.f
        v, psi = f.x[2, 0], f.x[3, 0]
        F = np.eye(self.dim_x)
        F[0, 2], F[0, 3] = T * np.cos(psi), -T * v * np.sin(psi)
        F[1, 2], F[1, 3] = T * np.sin(psi), T * v * np.cos(psi)
        f.F, f.Q, f.T = F, np.diag(self.q * T), T
        f.predict()

    def update(self, z: NDArray[np.float64], R: NDArray[np.float64], mask: NDArray[np.bool_]) -> float:
        """Update with the masked rows of ``z`` (4,) and ``R`` (4, 4); returns the NIS."""
        idx = np.flatnonzero(mask)
        if idx.size == 0:
            return float("nan")
        H = self.measurement_matrix(idx)

        def residual(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
            r = a - b
            if 3 in idx:
                j = int(np.flatnonzero(idx == 3)[0])
                r[j, 0] = wrap_angle(r[j, 0])
            return r

        self.f.update(z[idx].reshape(-1, 1), lambda x: H, lambda x: H @ x, R=R[np.ix_(idx, idx)],
                      residual=residual)
        for i in self.angle_states:
            self.f.x[i, 0] = wrap_angle(self.f.x[i, 0])
        y = self.f.y
        return float((y.T @ np.linalg.inv(self.f.S) @ y).item())


class FilterpyHeadingBiasEkf(FilterpyPolarEkf):
    """The beyond-the-paper variant (:mod:`pocketnav.fusion.ekf_hb`): a fifth state, the PDR
    heading bias ``b`` (random walk), measured through ``psi_pdr = psi + b``."""

    dim_x = 5
    angle_states = (3, 4)

    @staticmethod
    def process_noise_per_s(cfg: EkfConfig) -> NDArray[np.float64]:
        return np.r_[cfg.q_per_s, cfg.q_bias_rad2ps]

    def measurement_matrix(self, idx: NDArray[np.int64]) -> NDArray[np.float64]:
        H = np.zeros((4, 5))
        H[:4, :4] = np.eye(4)
        H[3, 4] = 1.0
        return H[idx]


def run_filterpy_ekf(x0: ArrayLike, cfg: EkfConfig, t0_s: float, t_s: ArrayLike,
                     z: NDArray[np.float64], R: NDArray[np.float64],
                     mask: NDArray[np.bool_]) -> NDArray[np.float64]:
    """The batch run of :class:`FilterpyPolarEkf` (same arguments as
    :func:`pocketnav.fusion.ekf.run_ekf`); returns the (n, 2) positions, m."""
    f = FilterpyPolarEkf(x0, np.diag(cfg.p0_diag), cfg)
    t = np.asarray(t_s, float)
    out = np.empty((len(t), 2))
    t_prev = t0_s
    for k in range(len(t)):
        f.predict(float(t[k] - t_prev))
        t_prev = float(t[k])
        f.update(z[k], R[k], mask[k])
        out[k] = f.f.x[:2, 0]
    return out


class FilterpyTcEkf(FilterpyHeadingBiasEkf):
    """The tightly-coupled variant (:mod:`pocketnav.fusion.ekf_tc`) on filterpy: the heading-bias
    model, each epoch the PDR rows then one scalar filterpy update per range (``h = |p - a|``,
    Jacobian with the floored distance; gate, Huber inflation and order from that module's
    documented equations, see the module docstring for how they differ from the code's).

    With ``cfg.range_bias_sigma_m > 0`` the state carries ``n_anchors`` range biases: dense
    ``F = diag(F_cv, exp(-T / tau) I)``, ``Q = diag(q T, sigma^2 (1 - exp(-2 T / tau)) I)``, the
    PDR rows as one 2-row filterpy update, and ``h = |p - a_i| + beta_anchor(i)``."""

    def __init__(self, x0: ArrayLike, cfg: TcEkfConfig, n_anchors: int = 0):
        q = EkfConfig(q_xy_m2ps=cfg.q_xy_m2ps, q_v_m2ps3=cfg.q_v_m2ps3,
                      q_psi_rad2ps=cfg.q_psi_rad2ps, q_bias_rad2ps=cfg.q_bias_rad2ps)
        self.n_bias = int(n_anchors) if cfg.range_bias_sigma_m > 0 else 0
        self.dim_x = 5 + self.n_bias
        x = np.asarray(x0, float).reshape(-1)
        x = np.r_[x, 0.0] if len(x) == 4 else x
        x = np.r_[x, np.zeros(self.n_bias)] if len(x) == 5 else x
        P0 = np.diag(np.r_[cfg.p0_diag, np.full(self.n_bias, cfg.range_bias_sigma_m ** 2)])
        super().__init__(x, P0, q)
        self.tc = cfg

    def measurement_matrix(self, idx: NDArray[np.int64]) -> NDArray[np.float64]:
        H = np.zeros((4, self.dim_x))
        H[:4, :4] = np.eye(4)
        H[3, 4] = 1.0
        return H[idx]

    def predict(self, T: float) -> None:
        if not self.n_bias:
            super().predict(T)
            return
        f, c = self.f, self.tc
        v, psi = f.x[2, 0], f.x[3, 0]
        phi = np.exp(-T / c.range_bias_tau_s)
        F = np.eye(self.dim_x)
        F[0, 2], F[0, 3] = T * np.cos(psi), -T * v * np.sin(psi)
        F[1, 2], F[1, 3] = T * np.sin(psi), T * v * np.cos(psi)
        F[5:, 5:] *= phi
        qd = np.r_[self.q * T, np.full(self.n_bias, c.range_bias_sigma_m ** 2 * (1 - phi * phi))]
        f.F, f.Q, f.T = F, np.diag(qd), T
        f.x[5:, 0] *= phi  # the biases' decay; predict_x moves x and y
        f.predict()

    def update_epoch(self, v: float, psi: float, a: NDArray[np.float64], d: NDArray[np.float64],
                     s: NDArray[np.float64],
                     anchor: NDArray[np.int64] | None = None) -> tuple[float, int, int, int]:
        """One epoch (speed, heading, ranges ``d`` to anchors ``a`` with std ``s``, anchor-table
        rows ``anchor`` with the range biases); returns ``(nis, dof, n_used, n_gated)``."""
        c = self.tc
        z = np.array([0.0, 0.0, v, psi])
        mask = np.array([False, False, np.isfinite(v), np.isfinite(psi)])
        nis = 0.0
        dof = int(mask.sum())
        if dof:
            nis += self.update(np.where(mask, z, 0.0), c.r_pdr, mask)
        idx = list(range(len(d)))
        order = sorted(idx, key=lambda j: float(d[j])) if c.order == "nearest" else idx
        n_used = n_gated = 0
        for i in order:
            f = self.f
            ax, ay = a[i]
            b = 5 + int(anchor[i]) if self.n_bias and anchor is not None else -1
            diff = f.x[:2, 0] - a[i]
            rho = float(np.hypot(*diff))
            H = np.zeros((1, self.dim_x))
            H[0, :2] = diff / max(rho, c.min_dist_m)
            if b >= 0:
                H[0, b] = 1.0
            r = (c.range_k * s[i]) ** 2 + c.range_r0_m2
            y = d[i] - rho - (f.x[b, 0] if b >= 0 else 0.0)
            S = float((H @ f.P @ H.T).item()) + r
            if c.gate_chi2 > 0 and abs(y) > math.sqrt(c.gate_chi2 * S):  # outside the chi2(1) gate
                n_gated += 1
                continue
            if c.huber_c > 0:  # Huber IRLS weight on the normalised innovation
                w = min(1.0, c.huber_c / max(abs(y) / math.sqrt(S), 1e-300))
                r = r / w

            def hx(x: NDArray[np.float64], ax: float = ax, ay: float = ay,
                   b: int = b) -> NDArray[np.float64]:
                return np.array([[np.hypot(x[0, 0] - ax, x[1, 0] - ay) + (x[b, 0] if b >= 0 else 0.0)]])

            f.update(np.array([[d[i]]]), lambda x, H=H: H, hx, R=np.array([[r]]))
            for j in self.angle_states:
                f.x[j, 0] = wrap_angle(f.x[j, 0])
            nis += float((f.y.T @ np.linalg.inv(f.S) @ f.y).item())
            n_used += 1
        dof += n_used
        return (nis if dof else np.nan), dof, n_used, n_gated


def run_filterpy_tc(x0: ArrayLike, cfg: TcEkfConfig, t0_s: float, t_s: ArrayLike,
                    v_mps: ArrayLike, heading_rad: ArrayLike, offsets: ArrayLike,
                    anchor_xy_m: NDArray[np.float64], d_m: NDArray[np.float64],
                    sigma_m: NDArray[np.float64], anchor: NDArray[np.int64] | None = None,
                    n_anchors: int = 0) -> NDArray[np.float64]:
    """The batch run of :class:`FilterpyTcEkf` (same arguments as
    :func:`pocketnav.fusion.ekf_tc.run_ekf_tc`); returns the (n, 2) positions, m."""
    f = FilterpyTcEkf(x0, cfg, n_anchors)
    t = np.asarray(t_s, float)
    v = np.asarray(v_mps, float)
    h = np.asarray(heading_rad, float)
    o = np.asarray(offsets)
    out = np.empty((len(t), 2))
    t_prev = t0_s
    for k in range(len(t)):
        f.predict(float(t[k] - t_prev))
        t_prev = float(t[k])
        a, b = o[k], o[k + 1]
        f.update_epoch(float(v[k]), float(h[k]), anchor_xy_m[a:b], d_m[a:b], sigma_m[a:b],
                       None if anchor is None else anchor[a:b])
        out[k] = f.f.x[:2, 0]
    return out
