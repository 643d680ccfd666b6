"""The pipeline: calibrate-and-tune, run methods, evaluate a session, write the outputs.

``pocketnav demo``, ``evaluate``, ``track`` and ``calibrate`` and the study scripts call these
functions instead of assembling the blocks themselves:

- :func:`calibrate_and_tune`: the RSS models and the step model (:func:`pocketnav.calibration.calibrate`)
  and every filter's tuned configuration (:func:`pocketnav.tuning.tune_fusion`), as one
  :class:`~pocketnav.model.PositioningModel`;
- :func:`resolve_fusion`: the filters' configuration of a command, from the model read once and an
  optional ``--ekf-config`` file;
- :func:`evaluate_tracks` / :func:`evaluate_run`: the tracks of a session against its landmark
  reference (and its exact truth when simulated), the paper's five apart from the others;
- :func:`write_tracks`: one self-describing CSV per method;
- :func:`track_session`: the ``track`` command (``evaluate``, which also writes a report, is
  :func:`pocketnav.evaluate.evaluate_session`).

Evaluation as in the paper: the error of a method at epoch ``k`` is ``|p_hat(t_k) - p_ref(t_k)|``
over the epochs inside the landmark span (:mod:`pocketnav.reference`) where the method has a
position (WLS methods have none without a fix: those epochs are excluded from its statistics and
counted as ``n_no_fix``; the availability is ``fix_share``); statistics by :mod:`pocketnav.metrics`.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pocketnav import __version__
from pocketnav.epochs import EPOCH_S, n_epochs
from pocketnav.errors import ConfigError, InputError
from pocketnav.fusion import ahead
from pocketnav.fusion.config import CONFIG_KEYS, EkfConfig, FusionConfig
from pocketnav.fusion.methods import MethodsResult, method_spec, run_methods
from pocketnav.imu import StepModel
from pocketnav.imu.step_model import load_step_model
from pocketnav.metrics import anchor_stats, error_stats, improvements, nis_summary, track_errors
from pocketnav.model import FORMAT_NAME, PositioningModel, load_model
from pocketnav.records import Trajectory
from pocketnav.reference import positions_source, reference_positions, truth_positions
from pocketnav.rss.models import RssModels
from pocketnav.session import Session, read_session
from pocketnav.trackio import require_georeference, write_track_csv, write_track_geojson

if TYPE_CHECKING:  # imported on use: ``track`` needs neither the calibration nor the tuning
    from pocketnav.calibration import CalibrationConfig
    from pocketnav.tuning import TuningResult

__all__ = ["apply_tuning", "calibrate_and_tune", "can_tune", "evaluate_run", "evaluate_tracks",
           "paper_tracks", "read_fusion_file", "resolve_fusion", "step_model_of", "track_session",
           "write_tracks"]


def can_tune(session: Session) -> bool:
    """Whether a session can tune the filters: IMU, WiFi, and truth or >= 2 landmarks."""
    return session.imu is not None and bool(session.wifi) and positions_source(session) is not None


def step_model_of(steps: StepModel | str | Path) -> tuple[StepModel, str | None]:
    """A step model and the file it came from: a :class:`StepModel`, or the path of a
    ``pocketnav calibrate-steps`` file (or of a model file, whose step model is taken)."""
    if isinstance(steps, StepModel):
        return steps, None
    return load_step_model(steps), str(steps)


def calibrate_and_tune(sessions: Sequence[Session], config: CalibrationConfig | None = None,
                       tune: bool = True, steps: StepModel | str | Path | None = None,
                       ) -> tuple[PositioningModel, dict[str, TuningResult] | None]:
    """Fit the positioning model on ``sessions`` and, with ``tune`` and a first session that
    :func:`can_tune`, tune every filter on the first session and store the configuration in the
    model (``model.fusion``; the summaries in ``model.fit_stats["fusion_tuning"]``). Returns the
    model and the tuning results (None when not tuned).

    ``steps`` (a :class:`StepModel` or a ``calibrate-steps`` file, :func:`step_model_of`) is the
    step model to use instead of fitting one; the tuning then runs with it, and the model file
    records where it came from (``fit_stats["step_model_from"]``)."""
    from pocketnav.calibration import CalibrationConfig, calibrate
    from pocketnav.tuning import tune_fusion

    cfg = config if config is not None else CalibrationConfig()
    given = None if steps is None else step_model_of(steps)
    if given is not None:
        cfg = dataclasses.replace(cfg, fit_step_model=False)
    model = calibrate(list(sessions), cfg)
    if given is not None:
        model.step_model = given[0]
        model.fit_stats["step_model"] = given[0].to_dict()
        model.fit_stats["step_model_from"] = given[1] or "given"
    if not tune or not can_tune(sessions[0]):
        return model, None
    fusion, res = tune_fusion(sessions[0], model)
    apply_tuning(model, res)
    return model, res


def apply_tuning(model: PositioningModel, res: Mapping[str, TuningResult]) -> None:
    """Store the filters' tuning in the model: ``model.fusion`` (:func:`pocketnav.tuning.fusion_of`)
    and the summaries in ``model.fit_stats["fusion_tuning"]``."""
    from pocketnav.tuning import fusion_of

    model.fusion, model.fusion_tuned = fusion_of(res), True
    model.fit_stats["fusion_tuning"] = {k: r.to_dict() for k, r in res.items()}


def read_fusion_file(path: str | Path) -> dict[str, Any]:
    """The filter configurations a file gives, by :class:`FusionConfig` key: a model file (its
    ``fusion``), a ``results.json`` / ``metrics.json`` (its ``config`` block), an object of
    ``FusionConfig`` keys, or an object of :class:`EkfConfig` values (then both loosely-coupled
    filters use it). A results file without ``ekf_hb`` gives its ``ekf`` to the heading-bias filter
    too."""
    p = Path(path)
    try:
        d = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError("filter configuration file not found", p) from None
    except json.JSONDecodeError as exc:
        raise InputError(f"malformed JSON ({exc.msg})", p, exc.lineno) from None
    except UnicodeDecodeError:
        raise InputError("not a text (UTF-8) file", p) from None
    if not isinstance(d, dict):
        raise InputError("expected a JSON object of filter configuration values", p, 1)
    try:
        if d.get("format") == FORMAT_NAME:
            m = PositioningModel.from_dict(d, p)
            return {k: m.fusion.of(k) for k in CONFIG_KEYS} if m.fusion_tuned else {}
        if isinstance(d.get("config"), dict) and "ekf" in d["config"]:
            d = d["config"]
        if isinstance(d.get("ekf"), dict):
            block = {k: d[k] for k in CONFIG_KEYS if isinstance(d.get(k), dict)}
            fc = FusionConfig.from_dict(block)
            return {k: fc.of(k) for k in block} | {"ekf_hb": fc.ekf_hb}
        cfg = EkfConfig.from_dict(d)
        return {"ekf": cfg, "ekf_hb": cfg}
    except ConfigError as exc:
        raise ConfigError(f"{p}: {exc}") from None


def resolve_fusion(model: PositioningModel | None, ekf_config: str | Path | None = None
                   ) -> FusionConfig:
    """The filters' configuration of a command: the model's (tuned by ``pocketnav calibrate``),
    else the defaults, with what an ``--ekf-config`` file gives (:func:`read_fusion_file`)
    replacing it."""
    base = model.fusion if model is not None else FusionConfig()
    return base.replace(**read_fusion_file(ekf_config)) if ekf_config is not None else base


def evaluate_tracks(session: Session, tracks: Mapping[str, Trajectory], epoch_s: float = EPOCH_S,
                    ) -> dict[str, Any]:
    """Errors and statistics of each method's track on one session.

    Returns
    -------
    dict
        JSON-ready: ``methods`` (stats against the landmark reference, plus ``fix_share``,
        ``n_no_fix`` and, for filters, ``nis``), ``anchors``, ``improvements_pct``, ``reference``
        (landmark count, time span, length), and when truth exists ``methods_vs_truth`` and
        ``reference_vs_truth``.
    """
    lm = session.landmarks
    if lm is None or len(lm) < 2:
        raise InputError("evaluation needs the session's landmark presses (at least two)",
                         session.path)
    out: dict[str, Any] = {"methods": {}}
    truth = session.truth
    if truth is not None:
        out["methods_vs_truth"] = {}
    for name, tr in tracks.items():
        inside = (tr.t_s >= lm.t_s[0]) & (tr.t_s <= lm.t_s[-1])
        e = track_errors(tr, reference_positions(lm, tr.t_s))
        st = error_stats(e[inside])
        n_in = int(inside.sum())
        have = int(np.sum(inside & tr.has_fix))
        st["fix_share"] = (have / n_in) if n_in else None
        st["n_no_fix"] = n_in - have
        if "nis" in tr.extra and "nis_dof" in tr.extra:
            st["nis"] = nis_summary(tr.extra["nis"], tr.extra["nis_dof"])
        out["methods"][name] = st
        if truth is not None:
            et = track_errors(tr, truth_positions(truth, tr.t_s))
            out["methods_vs_truth"][name] = error_stats(et[inside])
    seg = np.hypot(np.diff(lm.x_m), np.diff(lm.y_m))
    out["reference"] = {"n_landmarks": len(lm), "t_first_s": float(lm.t_s[0]),
                        "t_last_s": float(lm.t_s[-1]), "length_m": float(seg.sum())}
    if truth is not None:
        t0 = session.t_start_s
        te = t0 + epoch_s * (np.arange(n_epochs(t0, session.t_end_s, epoch_s)) + 1.0)
        te = te[(te >= lm.t_s[0]) & (te <= lm.t_s[-1])]
        d = reference_positions(lm, te) - truth_positions(truth, te)
        out["reference_vs_truth"] = error_stats(np.hypot(d[:, 0], d[:, 1]))
    out["anchors"] = anchor_stats(session, epoch_s)
    out["improvements_pct"] = improvements(out["methods"])
    return out


def paper_tracks(res: MethodsResult, paper: bool = True) -> dict[str, Trajectory]:
    """The tracks of the paper's five methods (``paper=False``: of the others), in table order."""
    return {k: v for k, v in res.tracks.items() if method_spec(k).paper == paper}


def evaluate_run(session: Session, res: MethodsResult) -> dict[str, Any]:
    """:func:`evaluate_tracks` of the paper's methods, with the other methods' statistics under
    ``beyond_paper.methods`` (against the landmark reference) and, when the session has truth,
    ``beyond_paper.methods_vs_truth`` (the same key layout as ``methods_vs_truth``)."""
    metrics = evaluate_tracks(session, paper_tracks(res))
    extra = paper_tracks(res, paper=False)
    if extra:
        ev = evaluate_tracks(session, extra)
        metrics["beyond_paper"] = {k: ev[k] for k in ("methods", "methods_vs_truth") if k in ev}
    return metrics


def method_config(name: str, fusion: FusionConfig) -> dict[str, Any] | None:
    """The configuration a method ran with, as written in its track's header (None: no filter)."""
    spec = method_spec(name)
    if spec.filter == "particle":  # untuned, not in the model file (docs/map_aware.md)
        from pocketnav.fusion.particle import ParticleConfig
        return ParticleConfig().to_dict()
    key = spec.config_key
    return None if key is None else fusion.of(key).to_dict()


def write_tracks(folder: Path, res: MethodsResult, header: Mapping[str, Any]) -> None:
    """One ``track_<method>.csv`` per track of ``res`` in ``folder``, each with ``header`` plus
    the method and its configuration."""
    for m, tr in res.tracks.items():
        write_track_csv(folder / f"track_{m}.csv", tr, {"pocketnav": __version__, "method": m,
                                                        **header,
                                                        "config": method_config(m, res.fusion)})


def load_session_with(path: Path, load: Callable[[Path], Session] | None,
                      truth: bool = True) -> Session:
    """``load(path)``, or without ``load`` :func:`~pocketnav.session.read_session` (``truth``:
    whether it reads the session's exact truth)."""
    return load(path) if load is not None else read_session(path, truth=truth)


def _placement_of(res: MethodsResult) -> dict[str, Any] | None:
    """The detected pocket and its confidence of the IMU block's run (None without an IMU run);
    after a change of pocket also each placement segment (``segments``, :mod:`pocketnav.imu.handover`)."""
    imu = res.inputs.imu
    if imu is None or imu.pocket is None:
        return None
    out = imu.pocket.to_dict()
    if len(imu.segments) > 1:
        out["segments"] = [s.to_dict() for s in imu.segments]
    return out


def session_summary(session: Session) -> dict[str, Any]:
    """``pocketnav info``: :func:`pocketnav.info.summarize` plus the detected pocket of the IMU log
    (:func:`pocketnav.imu.segments.placement_summary`). Composed here because ``info`` sits below
    the IMU block in the layer contract."""
    from pocketnav.imu.segments import placement_summary
    from pocketnav.info import summarize

    placement = placement_summary(session.imu)
    if session.imu is not None:
        from pocketnav.imu.carry import walk_carry_changes

        changes = walk_carry_changes(session.imu, session.landmarks)  # as a venue walk's
        if changes:
            placement["changes"] = changes
    return {**summarize(session), "placement": placement}


def track_session(session_path: str | Path, model_path: str | Path | None, method: str,
                  out: str | Path, geojson: str | Path | None = None,
                  ekf_config: str | Path | None = None,
                  load: Callable[[Path], Session] | None = None,
                  steps: str | Path | None = None) -> tuple[Trajectory, list[str]]:
    """``pocketnav track``: one method's track on a session, written as a self-describing CSV
    (and optionally a GeoJSON). The model is read once. ``steps`` (a ``pocketnav calibrate-steps``
    file) replaces the model's step model, or gives the PDR one without a model. ``load`` reads the
    session (default: :func:`~pocketnav.session.read_session` without the exact truth, which a
    track never uses; the command passes the reader registry's read without it). Returns the
    track and the notes."""
    spec = method_spec(method)
    if spec.needs_imu and model_path is not None:  # a cold cache: compile the rest meanwhile
        ahead.start(ahead.kernels_of(spec))
    s = load_session_with(Path(session_path), load, truth=False)
    if geojson is not None:
        require_georeference(s)  # before any work: say why no GeoJSON can be written
    model = load_model(model_path) if model_path is not None else None
    if steps is not None:
        step_model = step_model_of(steps)[0]
        if model is not None:
            model = dataclasses.replace(model, step_model=step_model)
        elif spec.source == "none":  # the PDR alone: a model of nothing but the step model
            model = PositioningModel(rss=RssModels(), step_model=step_model)
    fusion = resolve_fusion(model, ekf_config)
    res = run_methods(s, model, [method], fusion, strict=True)
    tr = res.tracks[method]
    header = {"pocketnav": __version__, "method": method,
              "config": method_config(method, fusion) if spec.filter != "none" else None,
              "inputs": {"session": str(session_path),
                         "model": None if model_path is None else str(model_path),
                         **({} if steps is None else {"steps": str(steps)})},
              "notes": res.notes,
              "frame": "floor frame n: x_m east, y_m north, heading from +x CCW",
              "placement": _placement_of(res)}
    write_track_csv(out, tr, header)
    if geojson is not None:
        write_track_geojson(geojson, tr, s, {"pocketnav": __version__})
    return tr, res.notes
