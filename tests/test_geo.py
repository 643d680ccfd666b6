"""Lat/lon <-> floor frame: round trips, and agreement with independent formulas (Vincenty, radii
of curvature) on the real IPIN 2023 landmarks, beacons and tie points."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pocketnav.errors import InputError
from pocketnav.geo import (
    WGS84_A_M,
    WGS84_E2,
    WGS84_F,
    LocalFrame,
    ecef_to_geodetic,
    geodetic_to_ecef,
)
from pocketnav.readers.getsensordata import (
    frame_from_tie_points,
    read_ble_locations,
    read_getsensordata,
    read_tie_points,
)

FIX = Path(__file__).parent / "fixtures" / "getsensordata"


def vincenty_inverse(lat1, lon1, lat2, lon2):
    """Geodesic distance (m) and forward azimuth (rad, from north, clockwise) on WGS84.

    Independent textbook implementation (T. Vincenty, Survey Review 23(176), 1975).
    """
    a, f = WGS84_A_M, WGS84_F
    b = a * (1 - f)
    phi1, phi2 = math.radians(lat1), math.radians(lat2)
    L = math.radians(lon2 - lon1)
    U1, U2 = math.atan((1 - f) * math.tan(phi1)), math.atan((1 - f) * math.tan(phi2))
    sU1, cU1, sU2, cU2 = math.sin(U1), math.cos(U1), math.sin(U2), math.cos(U2)
    lam = L
    for _ in range(200):
        sl, cl = math.sin(lam), math.cos(lam)
        ss = math.hypot(cU2 * sl, cU1 * sU2 - sU1 * cU2 * cl)
        if ss == 0:
            return 0.0, 0.0
        cs = sU1 * sU2 + cU1 * cU2 * cl
        sig = math.atan2(ss, cs)
        sa = cU1 * cU2 * sl / ss
        c2a = 1 - sa * sa
        c2sm = cs - 2 * sU1 * sU2 / c2a if c2a else 0.0
        C = f / 16 * c2a * (4 + f * (4 - 3 * c2a))
        lam_new = L + (1 - C) * f * sa * (sig + C * ss * (c2sm + C * cs * (-1 + 2 * c2sm ** 2)))
        if abs(lam_new - lam) < 1e-14:
            lam = lam_new
            break
        lam = lam_new
    u2 = c2a * (a * a - b * b) / (b * b)
    A = 1 + u2 / 16384 * (4096 + u2 * (-768 + u2 * (320 - 175 * u2)))
    B = u2 / 1024 * (256 + u2 * (-128 + u2 * (74 - 47 * u2)))
    ds = B * ss * (c2sm + B / 4 * (cs * (-1 + 2 * c2sm ** 2) - B / 6 * c2sm * (-3 + 4 * ss ** 2)
                                  * (-3 + 4 * c2sm ** 2)))
    s = b * A * (sig - ds)
    az = math.atan2(cU2 * math.sin(lam), cU1 * sU2 - sU1 * cU2 * math.cos(lam))
    return s, az


def site_points():
    """All real lat/lon points of the site: POSI landmarks of both trials, beacons, tie points."""
    pts = []
    for name in ("trial01_posi.txt", "trial21_posi.txt"):
        s = read_getsensordata(FIX / name, LocalFrame(49.46114, 11.11094))
        pts += [tuple(p) for p in s.meta["landmarks_latlon_deg"]]
    pts += [(b["lat_deg"], b["lon_deg"]) for b in read_ble_locations(FIX / "BLE_Locations.csv")]
    pts += [(p["lat_deg"], p["lon_deg"]) for p in read_tie_points(FIX / "references.csv")]
    return np.array(pts)


def test_landmark_round_trip_and_direct_projection():
    frame = frame_from_tie_points(FIX / "references.csv")
    assert frame.name == "references.csv point 9999"
    for name in ("trial01_posi.txt", "trial21_posi.txt"):
        s = read_getsensordata(FIX / name, frame)
        ll = np.array(s.meta["landmarks_latlon_deg"])
        # landmarks placed by the reader == direct projection of the POSI lat/lon
        x, y = frame.to_local(ll[:, 0], ll[:, 1])
        np.testing.assert_allclose(s.landmarks.x_m, x, atol=1e-9)
        np.testing.assert_allclose(s.landmarks.y_m, y, atol=1e-9)
        # round trip back to lat/lon and into the frame again: far within 0.1 m
        lat, lon, _ = frame.to_geodetic(s.landmarks.x_m, s.landmarks.y_m)
        np.testing.assert_allclose(lat, ll[:, 0], atol=1e-10)
        np.testing.assert_allclose(lon, ll[:, 1], atol=1e-10)
        x2, y2 = frame.to_local(lat, lon)
        err = np.hypot(x2 - s.landmarks.x_m, y2 - s.landmarks.y_m)
        assert err.max() < 1e-6
        # against an independent geodesic: distance and azimuth from the origin by Vincenty
        for (la, lo), xi, yi in zip(ll, s.landmarks.x_m, s.landmarks.y_m, strict=True):
            d, az = vincenty_inverse(frame.lat0_deg, frame.lon0_deg, la, lo)
            assert abs(math.hypot(xi, yi) - d) < 0.01
            assert abs(d * math.remainder(math.atan2(xi, yi) - az, 2 * math.pi)) < 0.01


def test_pairwise_distances_match_vincenty_on_every_site_point():
    pts = site_points()
    frame = frame_from_tie_points(FIX / "references.csv")
    x, y = frame.to_local(pts[:, 0], pts[:, 1])
    worst = 0.0
    for i in range(len(pts)):
        for j in range(i + 1, len(pts)):
            d, _ = vincenty_inverse(pts[i, 0], pts[i, 1], pts[j, 0], pts[j, 1])
            worst = max(worst, abs(math.hypot(x[j] - x[i], y[j] - y[i]) - d))
    assert worst < 0.01  # tangent-plane distortion at < 100 m is micrometres


def test_agrees_with_radii_of_curvature_formula():
    """A second, independent small-area projection: x = N cos(lat0) dlon, y = M dlat."""
    pts = site_points()
    lat0, lon0 = 49.4611419, 11.1109429
    frame = LocalFrame(lat0, lon0)
    x, y = frame.to_local(pts[:, 0], pts[:, 1])
    p0 = math.radians(lat0)
    w = 1 - WGS84_E2 * math.sin(p0) ** 2
    n_m = WGS84_A_M / math.sqrt(w)
    m_m = WGS84_A_M * (1 - WGS84_E2) / w ** 1.5
    x_ref = n_m * math.cos(p0) * np.radians(pts[:, 1] - lon0)
    y_ref = m_m * np.radians(pts[:, 0] - lat0)
    # the linearised formula is exact to first order; its second-order terms at < 100 m are < 1 mm
    assert np.max(np.hypot(x - x_ref, y - y_ref)) < 0.005


def test_tie_points_and_beacons_are_on_site():
    """references.csv gives lat/lon only (no metric coordinates): check the frame puts the tie
    points, beacons and landmarks of the venue (a museum hall of ~ 100 m) close together."""
    frame = frame_from_tie_points(FIX / "references.csv")
    pts = site_points()
    x, y = frame.to_local(pts[:, 0], pts[:, 1])
    assert np.max(np.hypot(x, y)) < 150.0
    ref = read_tie_points(FIX / "references.csv")
    x9, y9 = frame.to_local(ref[-1]["lat_deg"], ref[-1]["lon_deg"])
    assert ref[-1]["point_id"] == "9999" and abs(float(x9)) < 1e-9 and abs(float(y9)) < 1e-9


@settings(max_examples=200, deadline=None)
@given(lat0=st.floats(-85, 85), lon0=st.floats(-180, 180), dx=st.floats(-5000, 5000),
       dy=st.floats(-5000, 5000), up=st.floats(-100, 100))
def test_inverse_is_exact(lat0, lon0, dx, dy, up):
    f = LocalFrame(lat0, lon0, 50.0)
    lat, lon, h = f.to_geodetic(dx, dy, up)
    enu = f.to_enu(lat, lon, h)
    np.testing.assert_allclose(enu, [dx, dy, up], atol=1e-6)


def test_ecef_round_trip_poles_and_equator():
    lat = np.radians([-90.0, -45.0, 0.0, 30.0, 89.999, 90.0])
    lon = np.radians([0.0, 170.0, -120.0, 10.0, 45.0, 0.0])
    h = np.array([0.0, 1000.0, -50.0, 10.0, 3.0, 0.0])
    la, lo, hh = ecef_to_geodetic(geodetic_to_ecef(lat, lon, h))
    np.testing.assert_allclose(la, lat, atol=1e-12)
    np.testing.assert_allclose(hh, h, atol=1e-6)
    np.testing.assert_allclose(np.cos(lo[1:-1] - lon[1:-1]), 1.0, atol=1e-12)


@pytest.mark.parametrize("lat,lon", [(91.0, 0.0), (0.0, float("nan")), (-95.0, 10.0)])
def test_bad_coordinates_raise_input_error(lat, lon):
    with pytest.raises(InputError):
        LocalFrame(lat, lon)
    with pytest.raises(InputError):
        LocalFrame(0.0, 0.0).to_local([lat], [lon])
