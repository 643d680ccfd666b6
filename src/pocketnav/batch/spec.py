"""The batch spec: a TOML file naming the recordings, the model (or venue) and the methods.

The key tables below are the schema: :func:`parse_spec` accepts exactly these keys (an unknown
key, a wrong type or a value out of range is a :class:`~pocketnav.errors.ConfigError` naming the
file and the key), and :func:`schema_markdown` renders them for ``docs/batch.md`` (a test checks
that the page carries the generated text). Relative paths are relative to the spec file's folder.

A spec expands into :class:`Recording` s, one task each: every logfile or session folder its
``paths`` name (folders are searched, globs expanded), and every simulated scenario x seed.
"""

from __future__ import annotations

import glob
import hashlib
import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pocketnav.csvio import read_text
from pocketnav.errors import ConfigError, InputError
from pocketnav.sim.scenario import REQUIRED, Spec, schema_tables

__all__ = ["BATCH_KEYS", "MODEL_KEYS", "INPUT_KEYS", "SCHEMA_GROUPS", "Recording", "BatchSpec",
           "parse_spec", "load_spec", "schema_markdown", "SCENARIOS"]

SCENARIOS = {"paper-replica", "small-office"}
"""Scenario names that mean the packaged ``pocketnav/scenarios/<name>.toml``."""


def _s(default: Any, doc: str, kind: type = str, lo: float | None = None,
       hi: float | None = None, unit: str = "") -> Spec:
    return Spec(default, unit, doc, lo, hi, kind)


BATCH_KEYS: dict[str, Spec] = {
    "name": _s(REQUIRED, "Name of the batch (recorded in ``batch.json`` and the report)."),
    "methods": _s("all", "Methods to run: names of the method table (``pocketnav track --help``) "
                  "or, with ``model.venue``, of the venue methods; default every one (of the method table: "
                  "every one that needs no floor plan, as the demo runs them).", list),
    "evaluation": _s("landmarks", "Reference of the errors: ``landmarks`` (the landmark presses, "
                     "as ``evaluate`` and the paper) or ``truth`` (a simulated walk's exact path; a "
                     "recording without truth gets an error row). With ``model.venue`` the IPIN "
                     "score at the landmarks is used."),
    "retries": _s(2, "How many times a recording whose worker died is run again before it gets "
                  "an error row (the scheduler's ``allowed-failures``).", int, 0, 10),
    "figures": _s(False, "Write each simulated walk's track and error-CDF figures and the anchor "
                  "histogram into its recording folder (as ``pocketnav demo``).", bool),
    "keep_sessions": _s(False, "Keep the simulated session folders in ``OUT/<recording>/sessions`` "
                        "(default: simulate into a scratch folder and delete it).", bool),
}
MODEL_KEYS: dict[str, Spec] = {
    "file": _s("-", "A model file (``pocketnav calibrate``) used for every recording."),
    "venue": _s("-", "A venue file (``pocketnav venue build``): logfiles are tracked in the venue "
                "and scored like the IPIN competition (``pocketnav ipin-eval``)."),
    "calibrate_on": _s("-", "Session folders (or globs) to calibrate and tune a model on, once, "
                       "before the recordings run; it is saved as ``OUT/model.json``.", list),
    "calibration_walk": _s("calibration", "For simulated inputs without ``file`` / "
                           "``calibrate_on``: the walk of each simulation that calibrates and tunes "
                           "that seed's model (as ``pocketnav demo``); the other walks are "
                           "evaluated."),
    "tune": _s(True, "Tune the filters' noise values when calibrating (else their defaults).", bool),
}
INPUT_KEYS: dict[str, Spec] = {
    "paths": _s("-", "Logfiles, session folders, folders holding them (searched) and globs; each "
                "match is one recording, named by its file stem or folder name.", list),
    "scenario": _s("-", "A simulator scenario (``paper-replica``, ``small-office`` or a scenario "
                   "file, ``docs/scenarios.md``); each seed is one recording named "
                   "``<scenario>-seed<N>``."),
    "seeds": _s("-", "Seeds of the scenario (a list of integers).", list),
    "first_seed": _s("-", "With ``n_seeds``: the seeds ``first_seed .. first_seed + n_seeds - 1`` "
                     "(default first seed: the scenario's own).", int, 0),
    "n_seeds": _s("-", "How many consecutive seeds.", int, 1, 1_000_000),
    "walks": _s("all but the calibration walk", "The scenario's walks to evaluate.", list),
}
SCHEMA_GROUPS: tuple[tuple[str, str, dict[str, Spec]], ...] = (
    ("[batch]", "required: name", BATCH_KEYS),
    ("[model]", "at most one of file, venue, calibrate_on", MODEL_KEYS),
    ("[[inputs]]", "one or more; each gives paths or scenario", INPUT_KEYS),
)


@dataclass(frozen=True)
class Recording:
    """One task of the batch: a recording file/folder, or a scenario x seed."""

    name: str
    kind: str  # "file" or "sim"
    path: str = ""  # the recording (file kind) or the scenario file (sim kind)
    seed: int | None = None
    walks: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "kind": self.kind, "path": self.path, "seed": self.seed,
                "walks": list(self.walks)}


@dataclass(frozen=True)
class BatchSpec:
    """A parsed spec: the settings and the recordings, in spec order."""

    name: str
    file: str
    methods: tuple[str, ...]
    evaluation: str
    retries: int
    figures: bool
    keep_sessions: bool
    model: dict[str, Any]
    recordings: tuple[Recording, ...]
    raw: dict[str, Any] = field(default_factory=dict)
    sha256: str = ""

    @property
    def mode(self) -> str:
        """``venue`` (venue methods, IPIN score) or ``model`` (the method table)."""
        return "venue" if self.model.get("venue") else "model"


def _check(table: dict[str, Any], keys: dict[str, Spec], where: str, file: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in table.items():
        if k not in keys:
            raise ConfigError(f"{file}: {where}.{k}: unknown key (known: {', '.join(keys)})")
        s = keys[k]
        ok = isinstance(v, s.kind) and not (s.kind is int and isinstance(v, bool))
        if not ok:
            raise ConfigError(f"{file}: {where}.{k}: expected {s.kind.__name__}, got "
                              f"{type(v).__name__} {v!r}")
        if s.kind is list and not all(isinstance(x, (str, int)) and not isinstance(x, bool)
                                      for x in v):
            raise ConfigError(f"{file}: {where}.{k}: expected a list of strings or integers")
        if s.kind is int and ((s.lo is not None and v < s.lo) or (s.hi is not None and v > s.hi)):
            raise ConfigError(f"{file}: {where}.{k}: {v} is outside [{s.lo}, {s.hi}]")
        out[k] = v
    for k, s in keys.items():
        if s.default is REQUIRED and k not in out:
            raise ConfigError(f"{file}: {where}.{k}: required key missing")
    return out


def _resolve(base: Path, p: str) -> Path:
    q = Path(p).expanduser()
    return q if q.is_absolute() else base / q


def _expand_paths(base: Path, pats: list[Any], file: str, where: str) -> list[Path]:
    from pocketnav.venue.io import expand

    found: list[Path] = []
    for pat in pats:
        s = str(pat)
        full = str(_resolve(base, s))
        hits = sorted(glob.glob(full)) if glob.has_magic(s) else [full]
        if not hits:
            raise ConfigError(f"{file}: {where}: {s!r} matches nothing")
        try:
            found += expand(hits)
        except InputError as exc:
            raise ConfigError(f"{file}: {where}: {exc}") from None
    return list(dict.fromkeys(found))


def _scenario_file(base: Path, s: str) -> Path:
    from pocketnav.sim import REPLICA

    return REPLICA.parent / f"{s}.toml" if s in SCENARIOS else _resolve(base, s)


def parse_spec(d: dict[str, Any], file: str = "<spec>", base: Path | None = None) -> BatchSpec:
    """Validate a spec's tables (see the module docstring) and expand its recordings."""
    from pocketnav.sim import load_scenario

    base = Path(".") if base is None else base
    for k in d:
        if k not in ("batch", "model", "inputs"):
            raise ConfigError(f"{file}: [{k}]: unknown table (known: [batch], [model], [[inputs]])")
    if not isinstance(d.get("batch"), dict):
        raise ConfigError(f"{file}: [batch]: required table missing")
    b = _check(d["batch"], BATCH_KEYS, "batch", file)
    model = _check(d.get("model", {}), MODEL_KEYS, "model", file)
    given = [k for k in ("file", "venue", "calibrate_on") if k in model]
    if len(given) > 1:
        raise ConfigError(f"{file}: [model]: give at most one of file, venue, calibrate_on "
                          f"(got {', '.join(given)})")
    for k in ("file", "venue"):
        if k in model:
            p = _resolve(base, model[k])
            if not p.is_file():
                raise ConfigError(f"{file}: model.{k}: no such file {p}")
            model[k] = str(p)
    if "calibrate_on" in model:
        model["calibrate_on"] = [str(p) for p in _expand_paths(base, model["calibrate_on"], file,
                                                                "model.calibrate_on")]
    evaluation = b.get("evaluation", "landmarks")
    if evaluation not in ("landmarks", "truth"):
        raise ConfigError(f"{file}: batch.evaluation: expected 'landmarks' or 'truth', got "
                          f"{evaluation!r}")
    inputs = d.get("inputs")
    if not isinstance(inputs, list) or not inputs:
        raise ConfigError(f"{file}: [[inputs]]: at least one input table is required")
    recs: list[Recording] = []
    for i, t in enumerate(inputs):
        where = f"inputs[{i}]"
        if not isinstance(t, dict):
            raise ConfigError(f"{file}: {where}: expected a table")
        t = _check(t, INPUT_KEYS, where, file)
        if ("paths" in t) == ("scenario" in t):
            raise ConfigError(f"{file}: {where}: give exactly one of paths, scenario")
        if "paths" in t:
            bad = [k for k in ("seeds", "first_seed", "n_seeds", "walks") if k in t]
            if bad:
                raise ConfigError(f"{file}: {where}.{bad[0]}: only for a scenario input")
            for p in _expand_paths(base, t["paths"], file, f"{where}.paths"):
                recs.append(Recording(p.stem if p.is_file() else p.name, "file", str(p)))
            continue
        sf = _scenario_file(base, str(t["scenario"]))
        if not sf.is_file():
            raise ConfigError(f"{file}: {where}.scenario: no such scenario {t['scenario']!r} "
                              f"(packaged: {', '.join(sorted(SCENARIOS))}, or a file)")
        scen = load_scenario(sf)
        if "seeds" in t and ("first_seed" in t or "n_seeds" in t):
            raise ConfigError(f"{file}: {where}: give seeds or first_seed/n_seeds, not both")
        if "seeds" in t:
            seeds = [int(s) for s in t["seeds"]]
        else:
            seeds = [int(t.get("first_seed", scen.seed)) + j for j in range(int(t.get("n_seeds",
                                                                                     1)))]
        calib = model.get("calibration_walk", "calibration")
        walks = tuple(str(w) for w in t.get("walks", [w for w in scen.path_names if w != calib]))
        unknown = [w for w in walks if w not in scen.path_names]
        if unknown:
            raise ConfigError(f"{file}: {where}.walks: {unknown[0]!r} is not a walk of "
                              f"{scen.name} ({', '.join(scen.path_names)})")
        if not given and calib not in scen.path_names:
            raise ConfigError(f"{file}: {where}.scenario: {scen.name} has no walk {calib!r} to "
                              "calibrate on (set model.file, model.calibrate_on or "
                              "model.calibration_walk)")
        recs += [Recording(f"{scen.name}-seed{s}", "sim", str(sf), s, walks) for s in seeds]
    names = [r.name for r in recs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError(f"{file}: [[inputs]]: two recordings share the name {dup[0]!r} (each "
                          "gets the folder OUT/<name>)")
    if model.get("venue") and any(r.kind == "sim" for r in recs):
        raise ConfigError(f"{file}: model.venue: a venue tracks logfiles, not simulated scenarios")
    methods = _methods(b.get("methods"), bool(model.get("venue")), file)
    raw = {"batch": b, "model": model, "inputs": inputs}
    digest = hashlib.sha256(json.dumps(raw, sort_keys=True, default=str).encode()).hexdigest()
    return BatchSpec(str(b["name"]), file, methods, evaluation, int(b.get("retries", 2)),
                     bool(b.get("figures", False)), bool(b.get("keep_sessions", False)), model,
                     tuple(recs), raw, digest)


def _methods(given: list[Any] | None, venue: bool, file: str) -> tuple[str, ...]:
    from pocketnav.fusion.methods import TABLE, map_free_names
    from pocketnav.venue.track import METHODS as VENUE_METHODS

    known: tuple[str, ...] = tuple(VENUE_METHODS) if venue else tuple(TABLE)
    if given is None:
        return tuple(known) if venue else map_free_names()
    for m in given:
        if m not in known:
            raise ConfigError(f"{file}: batch.methods: unknown method {m!r} (known: "
                              f"{', '.join(known)})")
    return tuple(str(m) for m in given)


def load_spec(path: str | Path) -> BatchSpec:
    """Read and validate a spec file (:func:`parse_spec`)."""
    p = Path(path)
    try:
        d = tomllib.loads(read_text(p, "a batch spec (TOML)"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None
    return parse_spec(d, str(p), p.resolve().parent)


def schema_markdown() -> str:
    """The key tables of the schema as Markdown (pasted into ``docs/batch.md``)."""
    def cells(k: str, s: Spec) -> tuple[str, str]:
        d = s.default if s.default in (REQUIRED, "-") else (
            f"`{str(s.default).lower()}`" if isinstance(s.default, bool) else f"`{s.default}`")
        if isinstance(s.default, str) and " " in s.default:
            d = s.default
        return s.kind.__name__, d

    return schema_tables(SCHEMA_GROUPS, "type", cells)
