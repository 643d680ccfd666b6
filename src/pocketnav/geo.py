"""Latitude / longitude <-> the local metric floor frame ``n`` (x east, y north).

Model
-----
Positions on the WGS84 ellipsoid (semi-major axis ``a = 6378137 m``, flattening
``f = 1 / 298.257223563``, first eccentricity squared ``e2 = f (2 - f)``) are converted to
Earth-centred Earth-fixed (ECEF) coordinates

.. math::

    N(\\varphi) = a / \\sqrt{1 - e^2 \\sin^2\\varphi}, \\quad
    X = (N + h) \\cos\\varphi \\cos\\lambda, \\quad
    Y = (N + h) \\cos\\varphi \\sin\\lambda, \\quad
    Z = (N (1 - e^2) + h) \\sin\\varphi ,

and then rotated into the local tangent plane at the origin ``(phi0, lambda0, h0)`` (the ENU frame):

.. math::

    \\begin{bmatrix} e \\\\ n \\\\ u \\end{bmatrix} =
    \\begin{bmatrix}
      -\\sin\\lambda_0 & \\cos\\lambda_0 & 0 \\\\
      -\\sin\\varphi_0 \\cos\\lambda_0 & -\\sin\\varphi_0 \\sin\\lambda_0 & \\cos\\varphi_0 \\\\
       \\cos\\varphi_0 \\cos\\lambda_0 &  \\cos\\varphi_0 \\sin\\lambda_0 & \\sin\\varphi_0
    \\end{bmatrix}
    \\left( \\mathbf{X} - \\mathbf{X}_0 \\right).

``x_m = e`` (east), ``y_m = n`` (north), ``up_m = u``: exactly the floor frame of
:mod:`pocketnav.frames`. The inverse rotates back to ECEF and converts to geodetic coordinates with
Bowring's method, iterated to convergence (a few iterations give sub-micrometre agreement).
Source: B. Hofmann-Wellenhof, H. Lichtenegger, E. Wasle, *GNSS - Global Navigation Satellite
Systems*, Springer 2008, sections 5.6.1-5.6.2 (ECEF <-> ellipsoidal, local-level frame).

At indoor scales (a few hundred metres) the tangent plane differs from the ellipsoid surface by
``d^2 / (2 R)`` in height (~ 8 mm at 300 m) and the horizontal distance by ``~ d^3 / R^2``
(< 1 um): the floor frame is metric to far better than any indoor positioning method.

Degrees appear only at the edges (arguments named ``_deg``); radians inside.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pocketnav.errors import InputError

WGS84_A_M = 6378137.0
"""WGS84 semi-major axis, m."""
WGS84_F = 1.0 / 298.257223563
"""WGS84 flattening."""
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)
"""WGS84 first eccentricity squared."""
WGS84_B_M = WGS84_A_M * (1.0 - WGS84_F)
"""WGS84 semi-minor axis, m."""

FloatArray = NDArray[np.float64]


def _check_latlon(lat_deg: FloatArray, lon_deg: FloatArray, what: str) -> None:
    if lat_deg.shape != lon_deg.shape:
        raise InputError(f"{what}: latitude shape {lat_deg.shape} != longitude shape {lon_deg.shape}")
    if not (np.all(np.isfinite(lat_deg)) and np.all(np.isfinite(lon_deg))):
        raise InputError(f"{what}: latitude/longitude contain NaN or inf")
    if np.any(np.abs(lat_deg) > 90.0):
        raise InputError(f"{what}: latitude outside [-90, 90] degrees "
                         f"(found {float(lat_deg[np.argmax(np.abs(lat_deg))])!r})")
    if np.any(np.abs(lon_deg) > 360.0):
        raise InputError(f"{what}: longitude outside [-360, 360] degrees")


def geodetic_to_ecef(lat_rad: ArrayLike, lon_rad: ArrayLike, h_m: ArrayLike = 0.0) -> FloatArray:
    """WGS84 ellipsoidal coordinates to ECEF.

    Parameters
    ----------
    lat_rad, lon_rad : array_like, shape (...)
        Geodetic latitude and longitude, rad.
    h_m : array_like, broadcastable
        Ellipsoidal height, m.

    Returns
    -------
    (..., 3) float
        ECEF X, Y, Z, m.
    """
    lat = np.asarray(lat_rad, dtype=float)
    lon = np.asarray(lon_rad, dtype=float)
    h = np.asarray(h_m, dtype=float)
    s, c = np.sin(lat), np.cos(lat)
    n = WGS84_A_M / np.sqrt(1.0 - WGS84_E2 * s * s)
    x = (n + h) * c * np.cos(lon)
    y = (n + h) * c * np.sin(lon)
    z = (n * (1.0 - WGS84_E2) + h) * s
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


def ecef_to_geodetic(xyz_m: ArrayLike, n_iter: int = 5) -> tuple[FloatArray, FloatArray, FloatArray]:
    """ECEF to WGS84 ellipsoidal coordinates (Bowring's method, iterated).

    Parameters
    ----------
    xyz_m : (..., 3) array_like
        ECEF coordinates, m.
    n_iter : int
        Bowring iterations (each one reduces the latitude error by ~ e^2 squared; 5 is far beyond
        double precision near the Earth's surface).

    Returns
    -------
    lat_rad, lon_rad, h_m : (...) float
    """
    p = np.asarray(xyz_m, dtype=float)
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    lon = np.arctan2(y, x)
    r = np.hypot(x, y)
    ep2 = WGS84_E2 / (1.0 - WGS84_E2)
    beta = np.arctan2(z, (1.0 - WGS84_F) * r)  # parametric latitude, first guess
    lat = beta
    for _ in range(max(int(n_iter), 1)):
        lat = np.arctan2(z + ep2 * WGS84_B_M * np.sin(beta) ** 3,
                         r - WGS84_E2 * WGS84_A_M * np.cos(beta) ** 3)
        beta = np.arctan2((1.0 - WGS84_F) * np.sin(lat), np.cos(lat))
    s = np.sin(lat)
    n = WGS84_A_M / np.sqrt(1.0 - WGS84_E2 * s * s)
    # height along the normal, well-conditioned at all latitudes
    h = r * np.cos(lat) + (z + WGS84_E2 * n * s) * s - n
    return lat, lon, h


def _enu_rotation(lat0_rad: float, lon0_rad: float) -> FloatArray:
    """(3, 3) matrix mapping ECEF differences to (east, north, up)."""
    sl, cl = np.sin(lat0_rad), np.cos(lat0_rad)
    so, co = np.sin(lon0_rad), np.cos(lon0_rad)
    return np.array([[-so, co, 0.0],
                     [-sl * co, -sl * so, cl],
                     [cl * co, cl * so, sl]])


@dataclass(frozen=True)
class LocalFrame:
    """A local tangent-plane (ENU) floor frame anchored at a geodetic origin.

    Parameters
    ----------
    lat0_deg, lon0_deg : float
        Origin latitude and longitude (WGS84), degrees.
    h0_m : float
        Origin ellipsoidal height, m (irrelevant for 2-D indoor use; default 0).
    name : str
        Where the origin comes from (written into session metadata), e.g.
        ``"references.csv point 9999"``.

    Examples
    --------
    >>> f = LocalFrame(49.4611419, 11.1109429)
    >>> x, y = f.to_local(49.4612, 11.1110)
    """

    lat0_deg: float
    lon0_deg: float
    h0_m: float = 0.0
    name: str = ""

    def __post_init__(self) -> None:
        _check_latlon(np.array([self.lat0_deg], float), np.array([self.lon0_deg], float),
                      "LocalFrame origin")
        if not np.isfinite(self.h0_m):
            raise InputError("LocalFrame origin: h0_m must be finite")

    @property
    def _rot(self) -> FloatArray:
        return _enu_rotation(np.radians(self.lat0_deg), np.radians(self.lon0_deg))

    @property
    def _origin_ecef_m(self) -> FloatArray:
        return geodetic_to_ecef(np.radians(self.lat0_deg), np.radians(self.lon0_deg), self.h0_m)

    def to_enu(self, lat_deg: ArrayLike, lon_deg: ArrayLike, h_m: ArrayLike = 0.0) -> FloatArray:
        """Geodetic -> ENU.

        Parameters
        ----------
        lat_deg, lon_deg : array_like, shape (...)
            Degrees.
        h_m : array_like
            Ellipsoidal height, m (default: 0, i.e. the same height as a 0 m origin).

        Returns
        -------
        (..., 3) float
            east, north, up, m.
        """
        lat = np.asarray(lat_deg, dtype=float)
        lon = np.asarray(lon_deg, dtype=float)
        _check_latlon(np.atleast_1d(lat), np.atleast_1d(lon), "to_enu")
        xyz = geodetic_to_ecef(np.radians(lat), np.radians(lon), h_m)
        return (xyz - self._origin_ecef_m) @ self._rot.T

    def to_local(self, lat_deg: ArrayLike, lon_deg: ArrayLike,
                 h_m: ArrayLike | None = None) -> tuple[FloatArray, FloatArray]:
        """Geodetic -> floor frame ``(x_m, y_m)`` (x east, y north), m.

        ``h_m`` defaults to the origin's height (points on the same level surface).
        """
        enu = self.to_enu(lat_deg, lon_deg, self.h0_m if h_m is None else h_m)
        return enu[..., 0], enu[..., 1]

    def to_geodetic(self, x_m: ArrayLike, y_m: ArrayLike,
                    up_m: ArrayLike = 0.0) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Floor frame -> geodetic, the exact inverse of :meth:`to_enu`.

        Returns
        -------
        lat_deg, lon_deg, h_m : (...) float
        """
        e, n, u = np.broadcast_arrays(np.asarray(x_m, float), np.asarray(y_m, float),
                                      np.asarray(up_m, float))
        enu = np.stack([e, n, u], axis=-1)
        xyz = enu @ self._rot + self._origin_ecef_m
        lat, lon, h = ecef_to_geodetic(xyz)
        return np.degrees(lat), np.degrees(lon), h

    def to_dict(self) -> dict[str, float | str]:
        """JSON-ready description (for session metadata)."""
        return {"projection": "ENU tangent plane on WGS84 (x east, y north)",
                "lat0_deg": self.lat0_deg, "lon0_deg": self.lon0_deg, "h0_m": self.h0_m,
                "origin": self.name}
