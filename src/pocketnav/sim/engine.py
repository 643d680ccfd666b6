"""Putting the simulator together: one session per walk, one seed for everything.

Random streams: every component draws from its own generator, derived from the seed with a
:class:`numpy.random.SeedSequence` whose ``spawn_key`` names the component (a stable hash of the
walk name and the component name; building-level draws such as the shadowing fields are keyed by
the anchor id only, so every walk of a building sees the same fields). Adding a walk, an anchor or a
component therefore does not change the draws of the others, and the same seed gives byte-identical
files.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import numpy as np

from pocketnav import __version__
from pocketnav.errors import ConfigError
from pocketnav.frames import wrap_angle
from pocketnav.records import Anchors, ImuLog, Landmarks, Steps, Trajectory
from pocketnav.session import Session, new_meta, write_session
from pocketnav.sim.imu import (
    draw_errors,
    interp_rows,
    measure,
    placement_matrix,
    pocket_kinematics,
    sample_clock,
)
from pocketnav.sim.radio import ShadowingFields, shadowing_fields, simulate_wifi
from pocketnav.sim.scenario_types import Scenario
from pocketnav.sim.walker import simulate_motion


def _key(*names: str) -> tuple[int, ...]:
    return tuple(int.from_bytes(hashlib.sha256(n.encode()).digest()[:4], "little") for n in names)


def component_rng(seed: int, *names: str) -> np.random.Generator:
    """The generator of one named component (see the module docstring)."""
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=_key(*names)))


def _seed_of(rng: np.random.Generator | int | None, scenario: Scenario) -> int:
    if rng is None:
        return int(scenario.seed)
    if isinstance(rng, (int, np.integer)):
        return int(rng)
    if isinstance(rng, np.random.Generator):
        return int(rng.integers(0, 2**63 - 1))
    raise ConfigError(f"rng: expected a numpy Generator, an int seed or None, got {type(rng).__name__}")


_FIELDS_CACHE: dict[tuple[str, int], ShadowingFields] = {}


def building_fields(scenario: Scenario, seed: int) -> ShadowingFields:
    """The anchors' shadowing fields for this scenario and seed (cached: they are large)."""
    key = (repr((scenario.radio, scenario.floor.bbox_m, scenario.anchor_ids)), seed)
    if key not in _FIELDS_CACHE:
        if len(_FIELDS_CACHE) > 8:
            _FIELDS_CACHE.clear()
        rngs = [component_rng(seed, "building", "shadowing", a) for a in scenario.anchor_ids]
        _FIELDS_CACHE[key] = shadowing_fields(scenario, rngs)
    return _FIELDS_CACHE[key]


def simulate_session(scenario: Scenario, path_name: str,
                     rng: np.random.Generator | int | None = None) -> Session:
    """Simulate one walk of the scenario in memory.

    Parameters
    ----------
    scenario : Scenario
        From :func:`pocketnav.sim.load_scenario`.
    path_name : str
        One of ``scenario.path_names`` (e.g. ``"path1"``, ``"calibration"``).
    rng : Generator, int or None
        Seed (int), a generator (one integer is drawn from it as the seed) or None for the
        scenario's seed.

    Returns
    -------
    Session
        With ``imu``, ``wifi`` (every device with WiFi enabled), ``anchors``, ``landmarks``,
        ``truth`` (per IMU sample: ``heading_rad`` plus extra columns ``pitch_rad``, ``speed_mps``,
        ``gyr_bias_{x,y,z}_radps``, ``gyr_err_up_radps``, ``heading_drift_rad``), ``truth_steps`` and
        ``meta``.
    """
    walk = scenario.path(path_name)
    seed = _seed_of(rng, scenario)
    w = scenario.walker

    def g(component: str) -> np.random.Generator:
        return component_rng(seed, "walk", walk.name, component)

    motion = simulate_motion(w, walk, g("walker"))
    phone = scenario.devices["phone"]
    imu_m = phone.imu
    if imu_m is None:  # the loader always gives the phone an IMU model
        raise ConfigError("devices.phone.imu: missing IMU model")
    tilt = np.radians(w.placement_tilt_deg) * g("placement").standard_normal(3)
    c_tb = placement_matrix(walk.placement, tilt)
    kin = pocket_kinematics(motion, w, c_tb, scenario.latitude_deg, walk.placement.startswith("back"))
    t_imu, rate = sample_clock(imu_m, motion.duration_s, g("clock"))
    err = draw_errors(imu_m, g("imu-errors"), walk.gyro_turn_on_bias_dps, walk.gyro_scale_error)
    acc_true = interp_rows(t_imu, motion.t_s, kin.acc_b_mps2)
    gyr_true = interp_rows(t_imu, motion.t_s, kin.gyr_b_radps)
    acc, gyr, g_bias = measure(imu_m, t_imu, acc_true, gyr_true, err, rate, g("imu-noise"))
    imu = ImuLog(t_imu, acc, gyr, "phone")

    # truth per IMU sample
    c_nb = interp_rows(t_imu, motion.t_s, kin.c_nb.reshape(-1, 9)).reshape(-1, 3, 3)
    det_err_b = gyr_true @ (err.gyr_matrix - np.eye(3)).T + g_bias
    err_up = np.einsum("nj,nj->n", c_nb[:, 2, :], det_err_b)
    lat = np.radians(scenario.latitude_deg)
    err_up += 7.2921150e-5 * np.sin(lat)  # a heading integrator that ignores the Earth rate
    drift = np.concatenate([[0.0], np.cumsum(0.5 * (err_up[1:] + err_up[:-1]) * np.diff(t_imu))])
    heading = np.interp(t_imu, motion.t_s, motion.heading_rad)
    extra = {
        "pitch_rad": np.interp(t_imu, motion.t_s, motion.pitch_rad),
        "speed_mps": np.interp(t_imu, motion.t_s, motion.v_mps),
        "gyr_bias_x_radps": g_bias[:, 0], "gyr_bias_y_radps": g_bias[:, 1],
        "gyr_bias_z_radps": g_bias[:, 2],
        "gyr_err_up_radps": err_up, "heading_drift_rad": drift,
    }
    truth = Trajectory(t_imu, np.interp(t_imu, motion.t_s, motion.x_m),
                       np.interp(t_imu, motion.t_s, motion.y_m), "truth",
                       heading_rad=np.asarray(wrap_angle(heading)), extra={k: np.round(v, 9) for k, v in extra.items()})
    steps = Steps(motion.step_t_s, motion.step_len_m, motion.step_dpitch_rad)

    # landmark presses with human timing error
    lr = g("landmarks")
    press = motion.landmark_t_s + w.landmark_delay_s + w.landmark_sigma_s * lr.standard_normal(
        len(motion.landmark_t_s))
    press = np.clip(press, t_imu[0], t_imu[-1])
    press = np.maximum.accumulate(press) + np.arange(len(press)) * 1e-3
    landmarks = Landmarks(np.round(press, 3), motion.landmark_xy_m[:, 0], motion.landmark_xy_m[:, 1])

    fields = building_fields(scenario, seed)
    wifi = {}
    for name, dev in scenario.devices.items():
        if dev.wifi.enabled:
            wifi[name] = simulate_wifi(scenario, name, motion, fields, g(f"wifi-{name}"))
    anchors = Anchors(np.array(scenario.anchor_ids), scenario.anchor_xy_m[:, 0], scenario.anchor_xy_m[:, 1])

    h0 = float(motion.geometry.h0_rad[0])
    meta = new_meta(
        name=walk.name,
        start_pose={"x_m": float(walk.xy_m[0, 0]), "y_m": float(walk.xy_m[0, 1]),
                    "heading_rad": float(wrap_angle(h0))},
        devices={
            "phone": {"imu_rate_hz_claimed": imu_m.rate_hz_claimed, "placement": walk.placement,
                      "wifi": dev_dict(scenario, "phone")},
            **{n: {"wifi": dev_dict(scenario, n)} for n in scenario.devices if n != "phone"},
        },
        simulated={
            "scenario": scenario.name,
            "scenario_file": None if scenario.source_path is None else scenario.source_path.name,
            "scenario_sha256": scenario.sha256,
            "seed": seed,
            "path": walk.name,
            "role": walk.role,
            "placement": walk.placement,
            "walked_length_m": round(motion.walked_m, 3),
            "imu_rate_hz_mean": round(rate, 6),
            "gyro_turn_on_bias_dps": np.degrees(err.gyr_turn_on_radps).round(6).tolist(),
            "gyro_scale_error": np.round(np.diag(err.gyr_matrix) - 1.0, 6).tolist(),
            "step_model": {"a_m_per_rad": w.step_model_a_m_per_rad, "b_m": w.step_model_b_m},
            "stops_s": np.round(motion.stops_t_s, 3).tolist(),
            "simulator": f"pocketnav.sim {__version__}",
        },
        source=f"simulated by pocketnav {__version__} from scenario {scenario.name!r}",
        floor_plan={"outline": [list(p) for p in scenario.floor.outline_m],
               "walls": [[list(p) for p in w.points_m] for w in scenario.floor.walls]},
    )
    return Session(meta=meta, imu=imu, wifi=wifi, anchors=anchors, landmarks=landmarks, truth=truth,
                   truth_steps=steps)


def dev_dict(scenario: Scenario, name: str) -> dict[str, Any]:
    d = scenario.devices[name].wifi
    return {"scan_period_s": d.scan_period_s, "sensitivity_dbm": d.sensitivity_dbm}


def simulate(scenario: Scenario, out_dir: str | Path, seed: int | None = None,
             overwrite: bool = False) -> dict[str, Path]:
    """Simulate every walk of the scenario into ``out_dir/<walk name>/`` session folders.

    Parameters
    ----------
    scenario : Scenario
    out_dir : path
        Parent folder (created if needed).
    seed : int or None
        None: the scenario's own seed.
    overwrite : bool
        Replace existing session folders (otherwise an existing folder is an error).

    Returns
    -------
    dict of str -> Path
        Walk name -> session folder.
    """
    out_dir = Path(out_dir)
    seed = int(scenario.seed if seed is None else seed)
    if not overwrite:
        for name in scenario.path_names:
            if (out_dir / name).exists():
                from pocketnav.errors import InputError

                raise InputError("output folder already exists (pass overwrite=True / --force)",
                                 out_dir / name)
    return _write_all(out_dir, {name: (lambda n=name: simulate_session(scenario, n, seed))
                                for name in scenario.path_names}, overwrite)


def _write_all(out_dir: Path, make: dict[str, Any], overwrite: bool) -> dict[str, Path]:
    """Write every session ``make[name]()`` into ``out_dir/<name>/``, all or none: they are built in
    one hidden staging folder inside ``out_dir`` (``.simulate.tmp-PID-*``; an interrupt removes it,
    the next run removes one a killed run left) and renamed into place only when all are written."""
    import os
    import shutil
    import tempfile

    from pocketnav.csvio import remove_stale_temps
    from pocketnav.errors import InputError

    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        remove_stale_temps(out_dir / "simulate")
        staging = Path(tempfile.mkdtemp(prefix=f".simulate.tmp-{os.getpid()}-", dir=out_dir))
    except OSError as exc:
        raise InputError(f"cannot write the output: {exc.strerror or exc}", out_dir) from None
    out = {}
    try:
        for name, build in make.items():
            write_session(build(), staging / name)
        for name in make:  # the quick part: renames inside one folder
            dest = out_dir / name
            if dest.exists() and overwrite:
                old = staging / f".{name}.old"
                dest.rename(old)
            (staging / name).rename(dest)
            out[name] = dest
    except OSError as exc:
        raise InputError(f"cannot write the output: {exc.strerror or exc}", out_dir) from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return out
