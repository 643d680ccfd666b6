"""``pocketnav batch`` (issue 15): speed-up, per-task overhead, scale, faults.

- ``batch_five_seeds``: the five-seed replica study (``scripts/seeds.py``'s spec) with 2 workers
  against 1 worker, both on a LocalCluster, in one run (target >= 1.7x), and the two merged tables
  byte-identical (``PN_BENCH_BATCH_KEEP=DIR`` keeps both outputs in ``DIR``);
- ``batch_task_overhead``: recordings run as batch tasks on a warm 1-worker cluster against the
  same pipeline calls in this process (target <= 5 % per task; the cluster's start is a fixed cost
  per batch, reported apart), with the per-phase table of :mod:`batch_overhead` (ms of CPU per
  task by phase and thread) and, with ``PN_BENCH_BATCH_BASE``, another checkout's figures in the
  same run;
- ``batch_seed_overhead``: tuned simulated seeds, each split into its tasks, on a warm 1-worker
  cluster against the same steps called in this process (target <= 5 %);
- ``batch_scale``: a spec of ``PN_BENCH_BATCH_N`` (default 1,000) short simulated recordings: the
  merged table's rows and this process's memory (the LocalCluster's scheduler lives here) sampled
  through the run, peak and growth from the first quarter to the end (target: 1,000 rows and
  growth <= 50 MB);
- ``batch_engine_memory``: four batches of 40 short recordings on one engine, the memory left
  after each (dask's debug logs hold every task's arguments unless kept short);
- ``batch_kill_resume``: ``pocketnav batch`` in a subprocess killed (SIGKILL, the whole process
  group) once half the recordings are complete, then run again: the same ``table.csv`` as an
  uninterrupted run and only the unfinished recordings run (counted).

The machine these numbers come from may be shared: ``load_avg`` is recorded with each.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from pocketnav.batch import Engine, parse_spec, run_batch

TINY = """
[scenario]
name = "tiny"
seed = 1
[floor]
outline = [[0.0, 0.0], [30.0, 0.0], [30.0, 20.0], [0.0, 20.0]]
[[anchors]]
id = "a1"
x_m = 5.0
y_m = 10.0
[[anchors]]
id = "a2"
x_m = 25.0
y_m = 10.0
[[anchors]]
id = "a3"
x_m = 15.0
y_m = 3.0
[[anchors]]
id = "a4"
x_m = 15.0
y_m = 17.0
[devices.phone.wifi]
[[paths]]
name = "walk"
waypoints = [[2.0, 4.0], [12.0, 4.0]]
"""
CAL = """
[[paths]]
name = "calibration"
role = "calibration"
waypoints = [[2.0, 10.0], [20.0, 10.0], [20.0, 16.0], [4.0, 16.0]]
"""
METHODS = ["imu", "wls-phone", "ekf-phone"]


def _load() -> float:
    return round(os.getloadavg()[0], 2)


def _twice(kernels: dict) -> list[str]:
    """The kernels more than one worker compiled (the on-disk cache should prevent it)."""
    seen: dict[str, int] = {}
    for w in kernels.values():
        for k in w.get("compiled_kernels", []):
            seen[k] = seen.get(k, 0) + 1
    return sorted(k for k, c in seen.items() if c > 1)


def _busy_share(stream: list[dict], wall_s: float) -> dict[str, float]:
    """Per worker, the share of the run's wall time it spent computing tasks (from the task
    stream): near 1 on every worker means the tasks kept the workers busy, so a speed-up short of
    the worker count comes from each task running slower (the machine's other load), not from
    workers waiting for work."""
    out: dict[str, float] = {}
    for r in stream:
        for ss in r["startstops"]:
            if ss["action"] == "compute":
                out[r["worker"]] = out.get(r["worker"], 0.0) + ss["stop"] - ss["start"]
    return {w: round(v / wall_s, 3) for w, v in sorted(out.items())}


def _tiny(d: Path) -> tuple[Path, Path]:
    """The tiny one-walk scenario and a model calibrated (untuned) on its calibration walk."""
    from pocketnav.model import save_model
    from pocketnav.pipeline import calibrate_and_tune
    from pocketnav.session import read_session
    from pocketnav.sim import load_scenario, simulate

    (d / "tiny.toml").write_text(TINY, encoding="utf-8")
    (d / "tiny-cal.toml").write_text(TINY + CAL, encoding="utf-8")
    f = simulate(load_scenario(d / "tiny-cal.toml"), d / "cal", seed=7)
    model, _ = calibrate_and_tune([read_session(f["calibration"])], tune=False)
    save_model(model, d / "model.json")
    return d / "tiny.toml", d / "model.json"


def _timeline(tasks: dict, t_open: float, t_end: float) -> dict:
    """Per worker of a profiled run (``Engine.profile``): the CPU of its tasks, the wall time its
    tasks ran, and its idle time before its first task (cluster start, imports), between tasks and
    after its last one, all from the engine's opening (``t_open``, ``time.time``) to ``t_end``."""
    out: dict[str, dict] = {}
    for w in sorted({t["worker"] for t in tasks.values() if "worker" in t}):
        mine = sorted((t["start"], t["stop"], t["cpu_s"]) for t in tasks.values()
                      if t.get("worker") == w)
        gaps = sum(max(0.0, b[0] - a[1]) for a, b in zip(mine, mine[1:], strict=False))
        out[w] = {"n_tasks": len(mine), "cpu_s": round(sum(m[2] for m in mine), 3),
                  "task_wall_s": round(sum(m[1] - m[0] for m in mine), 3),
                  "idle_before_first_s": round(mine[0][0] - t_open, 3),
                  "idle_between_s": round(gaps, 3),
                  "idle_after_last_s": round(t_end - mine[-1][1], 3)}
    return out


def bench_five_seeds() -> dict:
    """Both runs profiled (``Engine(profile=True)``, :mod:`pocketnav.batch.profile`): with the
    wall-clock ratio come the speed-up the 1-worker run's CPU times allow on 2 workers (list
    schedule of the graph), each run's cluster start and each worker's CPU and idle time."""
    from pocketnav.batch.profile import predicted
    from pocketnav.sim import REPLICA, load_scenario

    seed0 = load_scenario(REPLICA).seed
    spec = parse_spec({"batch": {"name": "seeds"}, "inputs": [
        {"scenario": "paper-replica", "seeds": [seed0 + i for i in range(5)]}]}, "bench")
    d = Path(tempfile.mkdtemp(prefix="pn-bench-seeds-"))
    try:
        from distributed import get_task_stream

        la = _load()
        t, busy, start, lines, prof = {}, {}, {}, {}, {}
        for w in (1, 2):
            t0, e0 = time.perf_counter(), time.time()
            with Engine("local", workers=w, retries=spec.retries, profile=True) as eng, \
                    get_task_stream(client=eng.client) as stream:
                start[w] = time.perf_counter() - t0
                doc = run_batch(spec, d / f"w{w}", workers=w, progress=False, engine=eng)
                e1 = time.time()
                prof[w] = eng.profile()
            t[w] = time.perf_counter() - t0
            assert doc["counts"]["failed"] == 0, doc
            busy[w] = _busy_share(stream.data, t[w])
            lines[w] = _timeline(prof[w], e0, e1)
        same = all((d / "w1" / f).read_bytes() == (d / "w2" / f).read_bytes()
                   for f in ("table.csv", "summary.csv"))
        kernels = json.loads((d / "w2" / "batch.json").read_text())["kernels"]
        keep = os.environ.get("PN_BENCH_BATCH_KEEP")
        if keep:  # the two runs' outputs, e.g. to compare with another commit's tables
            shutil.copytree(d, keep, dirs_exist_ok=True)
            (Path(keep) / "profile.json").write_text(json.dumps(prof, indent=1))
    finally:
        shutil.rmtree(d, ignore_errors=True)
    pred = predicted(prof[1], 2)
    cpu2 = sum(v["cpu_s"] for v in lines[2].values())
    return {"name": "batch: five-seed replica study, 2 workers vs 1", "ours_s": t[2],
            "baseline": "the same spec with --workers 1", "baseline_s": t[1],
            "speedup": t[1] / t[2],
            "target": ">= 1.7x", "met": t[1] / t[2] >= 1.7 and same,
            "tables_identical": same,
            "predicted_speedup_from_1_worker_cpu": pred["predicted_speedup"],
            "critical_path_s": pred["critical_path_s"], "cpu_1_worker_s": pred["cpu_total_s"],
            "cpu_2_workers_s": cpu2, "cpu_by_kind_1_worker_s": pred["cpu_by_kind_s"],
            "cluster_start_s": start, "workers": lines,
            "kernels_2_workers": kernels,
            "workers_busy_share": busy,
            "kernels_compiled_by_two_workers": _twice(kernels),
            "load_avg": [la, _load()], "cpus": os.cpu_count()}


def bench_graph() -> dict:
    """The five-seed study's task graph on 1 worker with every task's CPU time recorded
    (``Engine(profile=True)``): the critical path and the 2-worker list-schedule makespan of that
    graph and those durations (:mod:`pocketnav.batch.profile`), i.e. the speed-up the graph allows
    on 2 workers whatever the machine's load (target: comfortably above 1.7x).
    ``PN_BENCH_BATCH_GRAPH=FILE`` writes every task's record to ``FILE``."""
    from pocketnav.batch.profile import predicted
    from pocketnav.sim import REPLICA, load_scenario

    seed0 = load_scenario(REPLICA).seed
    spec = parse_spec({"batch": {"name": "seeds"}, "inputs": [
        {"scenario": "paper-replica", "seeds": [seed0 + i for i in range(5)]}]}, "bench")
    d = Path(tempfile.mkdtemp(prefix="pn-bench-graph-"))
    try:
        la = _load()
        with Engine("local", workers=1, retries=spec.retries, profile=True) as eng:
            t0 = time.perf_counter()
            doc = run_batch(spec, d / "w1", workers=1, progress=False, engine=eng)
            wall = time.perf_counter() - t0
            tasks = eng.profile()
        assert doc["counts"]["failed"] == 0, doc
    finally:
        shutil.rmtree(d, ignore_errors=True)
    if os.environ.get("PN_BENCH_BATCH_GRAPH"):
        Path(os.environ["PN_BENCH_BATCH_GRAPH"]).write_text(json.dumps(tasks, indent=1))
    pred = predicted(tasks, 2)
    cpu = pred["cpu_total_s"]
    return {"name": "batch: the five-seed graph's structural speed-up on 2 workers",
            "ours_s": pred["makespan_2_workers_s"], "baseline": "the tasks' summed CPU time "
            "(1 worker)", "baseline_s": cpu, "target": ">= 1.8x predicted (the 1.7x target with a margin)",
            "met": (pred["predicted_speedup"] or 0.0) >= 1.8, **pred,
            "wall_1_worker_s": wall, "cpu_share_of_wall": cpu / wall,
            "load_avg": [la, _load()]}


def _tree_cpu() -> float:
    """CPU time (user + system) of this process and every live process under it (the
    LocalCluster's nannies and workers)."""
    import psutil

    me = psutil.Process()
    total = 0.0
    for p in [me, *me.children(recursive=True)]:
        try:
            c = p.cpu_times()
        except psutil.Error:
            continue
        total += c.user + c.system
    return total


def bench_cluster_start() -> dict:
    """The LocalCluster's start with 1 and with 2 workers, twice each: wall time and the CPU of
    this process and the nanny and worker processes (a fixed cost of every batch, larger with more
    workers: each is a nanny and a worker process importing dask and pocketnav)."""
    la = _load()
    runs: dict[int, list[dict[str, float]]] = {1: [], 2: []}
    for w in (1, 2, 1, 2):
        c0, t0 = _tree_cpu(), time.perf_counter()
        with Engine("local", workers=w):
            runs[w].append({"wall_s": time.perf_counter() - t0, "cpu_s": _tree_cpu() - c0})
    return {"name": "batch: the LocalCluster's start", "ours_s": min(r["wall_s"] for r in runs[2]),
            "baseline": "1 worker", "baseline_s": min(r["wall_s"] for r in runs[1]),
            "target": "-", "met": True, "runs": runs, "load_avg": [la, _load()]}


def _overhead_runs(n_rec: int = 6, n_runs: int = 3) -> dict:
    """One measurement of :func:`bench_task_overhead` with the ``pocketnav`` this process imports:
    ``n_rec`` recordings, ``n_runs`` rounds of (the pipeline called directly, :func:`run_file`
    called in this process, the batch on a warm 1-worker cluster), interleaved; every round's
    CPU, its phase counters and its thread clocks (:mod:`batch_overhead`)."""
    import batch_overhead as bo
    import pocketnav
    from pocketnav.batch.tasks import run_file
    from pocketnav.fusion.methods import run_methods
    from pocketnav.model import load_model
    from pocketnav.pipeline import evaluate_run, write_tracks
    from pocketnav.readers import load_session
    from pocketnav.sim import load_scenario, simulate

    d = Path(tempfile.mkdtemp(prefix="pn-bench-ovh-"))
    try:
        scen, model_path = _tiny(d)
        (d / "long.toml").write_text(TINY.replace(
            "[[2.0, 4.0], [12.0, 4.0]]",
            "[[2.0, 4.0], [28.0, 4.0], [28.0, 16.0], [2.0, 16.0], [2.0, 6.0], [26.0, 6.0]]"))
        recs = []
        for s in range(n_rec):
            f = simulate(load_scenario(d / "long.toml"), d / f"s{s}", seed=s)["walk"]
            recs.append(shutil.move(f, d / "recs" / f"walk{s}"))
        paths = [str(p) for p in recs]
        model = load_model(model_path)
        la = _load()

        def direct() -> tuple[float, float]:
            t0, c0 = time.perf_counter(), time.thread_time()
            for i, p in enumerate(paths):
                s = load_session(Path(p))
                res = run_methods(s, model, METHODS, model.fusion)
                m = evaluate_run(s, res)
                o = d / "direct" / str(i)
                o.mkdir(parents=True, exist_ok=True)
                (o / "metrics.json").write_text(json.dumps(m, indent=2, default=str))
                write_tracks(o, res, {"session": s.name})
            return time.perf_counter() - t0, time.thread_time() - c0

        def spec(names: list[str]):
            return parse_spec({"batch": {"name": "ovh", "methods": METHODS},
                               "model": {"file": str(model_path)},
                               "inputs": [{"paths": names}]}, "bench", d)

        ctx = {"out": str(d / "inproc"), "run_id": "bench", "methods": METHODS,
               "evaluation": "landmarks", "model": str(model_path)}
        (d / "inproc").mkdir()

        def body(k: str) -> float:
            c0 = time.thread_time()
            for i, p in enumerate(paths):
                r = run_file({"name": f"r{k}-{i}", "path": p, "key": "bench"}, ctx)
                assert r["rows"][0]["status"] == "ok", r
            return time.thread_time() - c0

        bo.install("task")
        bo.install("client")
        direct()  # warm this process
        body("warm")
        bo.take()
        runs, runs_direct, runs_body = [], [], []
        t0 = time.perf_counter()
        with Engine("local", workers=1, profile=True) as eng:
            t_start = time.perf_counter() - t0
            run_batch(spec(paths[:1]), d / "warm", engine=eng, progress=False)  # warm the worker
            eng.client.run(bo.install, "task")
            run_batch(spec(paths[:2]), d / "warm2", engine=eng, progress=False)
            eng.client.run(bo.take)
            eng.profile()
            bo.take()
            malloc = list(eng.client.run(bo.environ, "MALLOC_TRIM_THRESHOLD_").values())[0]
            for k in range(n_runs):
                runs_direct.append(direct())
                bo.take()  # only run_file's phases (direct may call the counted functions)
                runs_body.append(body(str(k)))
                body_phases = bo.take()
                sp = spec(paths)
                w0 = list(eng.client.run(bo.process_cpu).values())[0]
                wt0 = list(eng.client.run(bo.thread_cpu).values())[0]
                ct0 = bo.thread_cpu()
                t1, c1 = time.perf_counter(), time.process_time()
                run_batch(sp, d / f"b{k}", engine=eng, progress=False)
                wall, here = time.perf_counter() - t1, time.process_time() - c1
                ct1 = bo.thread_cpu()
                wt1 = list(eng.client.run(bo.thread_cpu).values())[0]
                work = list(eng.client.run(bo.process_cpu).values())[0] - w0
                body_cpu = sum(t["cpu_s"] for t in eng.profile().values())
                runs.append({"wall_s": wall, "task_cpu_s": body_cpu, "worker_cpu_s": work,
                             "client_scheduler_cpu_s": here,
                             "worker_threads": bo.diff(wt0, wt1),
                             "client_threads": bo.diff(ct0, ct1),
                             "worker_phases": list(eng.client.run(bo.take).values())[0],
                             "client_phases": bo.take(), "body_phases": body_phases})
    finally:
        shutil.rmtree(d, ignore_errors=True)
    return {"pocketnav": str(Path(pocketnav.__file__).parent), "n_tasks": n_rec,
            "worker_MALLOC_TRIM_THRESHOLD_": malloc, "runs": runs, "direct": runs_direct,
            "body": runs_body, "cluster_start_s": t_start, "load_avg": [la, _load()]}


def _overhead_summary(r: dict) -> dict:
    n = r["n_tasks"]
    runs = r["runs"]
    cpu_direct = min(c for _, c in r["direct"])
    task_cpu = min(x["task_cpu_s"] for x in runs)
    all_cpu = min(x["worker_cpu_s"] + x["client_scheduler_cpu_s"] for x in runs)
    return {"direct_cpu_per_task_s": cpu_direct / n, "task_cpu_per_task_s": task_cpu / n,
            "overhead_body_in_process_cpu_pct": 100 * (min(r["body"]) / cpu_direct - 1.0),
            "overhead_task_cpu_pct": 100 * (task_cpu / cpu_direct - 1.0),
            "overhead_all_cpu_pct": 100 * (all_cpu / cpu_direct - 1.0),
            "batch_cpu_per_task_s": (all_cpu - cpu_direct) / n,
            "overhead_wall_pct": 100 * (min(x["wall_s"] for x in runs)
                                        / min(w for w, _ in r["direct"]) - 1.0)}


def _dask_variants(variants: dict[str, dict], n_rec: int) -> dict[str, dict]:
    """:func:`_overhead_runs` with each ``{name: {dask key: value}}`` in place of the engine's own
    settings (:data:`pocketnav.batch.engine.DASK_CONFIG`), ``PN_BENCH_BATCH_ROUNDS`` rounds
    (default 2) of the variants in turn; the engine's settings restored after each."""
    from pocketnav.batch import engine

    results: dict[str, dict] = {}
    for _ in range(int(os.environ.get("PN_BENCH_BATCH_ROUNDS", "2"))):
        for name, cfg in variants.items():
            saved = dict(engine.DASK_CONFIG)
            engine.DASK_CONFIG.update(cfg)
            try:
                r = _overhead_runs(n_rec, 2)
            finally:
                engine.DASK_CONFIG.clear()
                engine.DASK_CONFIG.update(saved)
            r["dask"] = cfg
            if name in results:
                for k in ("runs", "direct", "body", "load_avg"):
                    results[name][k] += r[k]
            else:
                results[name] = r
    return results


def bench_task_overhead() -> dict:
    """Recordings as batch tasks on a warm 1-worker cluster against the same pipeline calls in
    this process, in CPU seconds (what the machine's other load changes far less than the wall
    time), two ways: the tasks' own CPU (``Engine(profile=True)``: the task body, with what the
    task adds: reading the model, the atomic folder, rows.json and the manifest's hashes), and
    everything the batch spent (the worker process's CPU, all its threads, and this process's:
    client and scheduler); and the task function itself (:func:`pocketnav.batch.tasks.run_file`)
    called in this process, interleaved with the direct calls. With the per-phase table
    (:mod:`batch_overhead`: ms of CPU per task by phase and by thread, the median of the runs;
    printed on stderr and kept as ``phase_table``).

    ``PN_BENCH_BATCH_BASE=SRC`` (the ``src`` folder of another checkout, e.g. ``/tmp/base32/src``)
    runs the measurement in subprocesses, alternately with that package and with this one
    (``PN_BENCH_BATCH_ROUNDS`` rounds, default 2), for the before / after in one run.
    ``PN_BENCH_BATCH_DASK='{"NAME": {"distributed.KEY": VALUE, ...}, ...}'`` measures the engine
    with each set of dask settings in place of its own (:func:`_dask_variants`; the first
    variant's figures are the headline). ``PN_BENCH_OVH_N`` recordings (default 6)."""
    import batch_overhead as bo

    n_rec = int(os.environ.get("PN_BENCH_OVH_N", "6"))
    base = os.environ.get("PN_BENCH_BATCH_BASE")
    variants = os.environ.get("PN_BENCH_BATCH_DASK")
    if variants:
        results = _dask_variants(json.loads(variants), n_rec)
    elif not base:
        results = {"this": _overhead_runs(n_rec)}
    else:
        import pocketnav

        own = str(Path(pocketnav.__file__).resolve().parent.parent)
        results = {}
        for _ in range(int(os.environ.get("PN_BENCH_BATCH_ROUNDS", "2"))):
            for label, src in (("base", base), ("this", own)):
                env = {**os.environ, "PYTHONPATH": src, "OMP_NUM_THREADS": "1"}
                env.pop("PN_BENCH_BATCH_BASE")
                env.pop("MALLOC_TRIM_THRESHOLD_", None)  # left by an older engine's nanny
                out = subprocess.run([sys.executable, __file__, "--overhead-child", str(n_rec)],
                                     env=env, capture_output=True, text=True, check=True).stdout
                r = json.loads(out)
                if label in results:
                    for k in ("runs", "direct", "body"):
                        results[label][k] += r[k]
                    results[label]["load_avg"] += r["load_avg"]
                else:
                    results[label] = r
    tab = bo.table(results, n_rec)
    print(tab, file=sys.stderr, flush=True)
    summ = {k: _overhead_summary(v) for k, v in results.items()}
    me = summ.get("this") or next(iter(summ.values()))
    return {"name": "batch: per-task overhead over the pipeline called directly (CPU)",
            "ours_s": me["task_cpu_per_task_s"],
            "baseline": "the same pipeline calls in-process (CPU)",
            "baseline_s": me["direct_cpu_per_task_s"], "target": "<= 5 % per task",
            "met": me["overhead_all_cpu_pct"] <= 5.0, **me, "variants": summ,
            "phase_table": tab, "n_tasks": n_rec, "runs": results}


N_SEED_ROUNDS = int(os.environ.get("PN_BENCH_SEED_ROUNDS", "2"))
"""Interleaved rounds of :func:`bench_seed_overhead` (each: the direct steps, then the batch)."""


def bench_seed_overhead() -> dict:
    """A tuned simulated seed split into tasks (simulate + calibrate, three grid searches, the
    model, the walk, the folder) on a warm 1-worker cluster, against the same steps called in this
    process (``calibrate_and_tune`` in one piece); runs interleaved, the fastest of each kept.
    Beside the wall times, the CPU of each: the direct steps' in this thread (the LocalCluster's
    scheduler runs in this process, and its threads' CPU is not the steps'), the batch's in this
    process and the cluster's processes (:func:`_tree_cpu`: the client, the scheduler, the nanny
    and the worker), which a loaded machine does not swing as it swings the walls."""
    from pocketnav.fusion.methods import run_methods
    from pocketnav.model import save_model
    from pocketnav.pipeline import calibrate_and_tune, evaluate_run, write_tracks
    from pocketnav.session import read_session
    from pocketnav.sim import load_scenario, simulate

    seeds = [11, 12, 13]
    d = Path(tempfile.mkdtemp(prefix="pn-bench-seed-"))
    try:
        (d / "tiny-cal.toml").write_text(TINY + CAL, encoding="utf-8")
        scen = load_scenario(d / "tiny-cal.toml")
        la = _load()

        cpu_direct: list[float] = []
        cpu_batch: list[float] = []

        def direct(k: int) -> float:
            t0, c0 = time.perf_counter(), time.thread_time()
            for seed in seeds:
                o = d / f"direct{k}" / str(seed)
                f = simulate(scen, o / "sessions", seed=seed)
                model, _ = calibrate_and_tune([read_session(f["calibration"])], tune=True)
                save_model(model, o / "model.json")
                s = read_session(f["walk"])
                res = run_methods(s, model, METHODS, model.fusion)
                (o / "metrics.json").write_text(json.dumps(evaluate_run(s, res), indent=2,
                                                           default=str))
                write_tracks(o / "walk", res, {"session": s.name})
            cpu_direct.append(time.thread_time() - c0)
            return time.perf_counter() - t0

        spec = parse_spec({"batch": {"name": "seed-ovh", "methods": METHODS},
                           "inputs": [{"scenario": str(d / "tiny-cal.toml"), "seeds": seeds}]},
                          "bench", d)
        t_direct, t_batch = [], []
        with Engine("local", workers=1) as eng:
            direct(9)  # warm this process
            run_batch(parse_spec({**spec.raw, "inputs": [{"scenario": str(d / "tiny-cal.toml"),
                                                          "seeds": [10]}]}, "bench", d),
                      d / "warm", engine=eng, progress=False)  # warm the worker
            cpu_direct.clear()
            for k in range(N_SEED_ROUNDS):
                t_direct.append(direct(k))
                t1, c1 = time.perf_counter(), _tree_cpu()
                doc = run_batch(spec, d / f"b{k}", engine=eng, progress=False)
                t_batch.append(time.perf_counter() - t1)
                cpu_batch.append(_tree_cpu() - c1)
                assert doc["counts"]["failed"] == 0, doc
    finally:
        shutil.rmtree(d, ignore_errors=True)
    ovh = min(t_batch) / min(t_direct) - 1.0
    # rounds paired (each round's batch against the direct steps just before it): the work itself
    # drifts from round to round by more than the overhead
    ovh_cpu = statistics.median(b / a for a, b in zip(cpu_direct, cpu_batch, strict=True)) - 1.0
    return {"name": "batch: a tuned simulated seed split into tasks, over the steps called directly",
            "ours_s": min(t_batch) / len(seeds), "baseline": "simulate + calibrate_and_tune + "
            "the walk's methods in-process", "baseline_s": min(t_direct) / len(seeds),
            "target": "<= 5 % per seed (CPU)", "met": ovh_cpu <= 0.05,
            "overhead_pct": 100 * ovh, "overhead_cpu_pct": 100 * ovh_cpu,
            "runs_direct_s": t_direct, "runs_batch_s": t_batch,
            "runs_direct_cpu_s": cpu_direct, "runs_batch_cpu_s": cpu_batch,
            "load_avg": [la, _load()]}


def bench_scale() -> dict:
    n = int(os.environ.get("PN_BENCH_BATCH_N", "1000"))
    d = Path(tempfile.mkdtemp(prefix="pn-bench-scale-"))
    try:
        scen, model_path = _tiny(d)
        spec = parse_spec({"batch": {"name": "scale", "methods": METHODS},
                           "model": {"file": str(model_path)},
                           "inputs": [{"scenario": str(scen), "first_seed": 0, "n_seeds": n}]},
                          "bench", d)
        la = _load()
        t0 = time.perf_counter()
        doc = run_batch(spec, d / "out", workers=2, progress=True)
        dt = time.perf_counter() - t0
        rows = (d / "out" / "table.csv").read_text().count("\n") - 1
        mem = doc["scheduler_memory_mb"]
        kernels = doc["kernels"]
    finally:
        shutil.rmtree(d, ignore_errors=True)
    growth = (mem["last"] or 0.0) - (mem.get("quarter") or mem["first"] or 0.0)
    return {"name": f"batch: {n} short simulated recordings", "ours_s": dt,
            "baseline": "-", "baseline_s": dt, "target": f"{n * len(METHODS)} rows, memory "
            "growth <= 50 MB", "met": rows == n * len(METHODS) and growth <= 50.0,
            "rows": rows, "recordings": n, "failed": doc["counts"]["failed"],
            "scheduler_peak_mb": mem["peak"], "scheduler_memory_mb": mem, "kernels": kernels,
            "kernels_compiled_by_two_workers": _twice(kernels),
            "growth_mb": growth, "load_avg": [la, _load()]}


def bench_engine_memory() -> dict:
    """Four batches of 40 short recordings on one open engine: this process's memory (the
    LocalCluster's scheduler lives here) after each, with gc run; what stays from a finished batch
    (target: < 0.5 MB a batch after the first)."""
    import gc

    from pocketnav.batch.engine import rss_mb

    d = Path(tempfile.mkdtemp(prefix="pn-bench-mem-"))
    try:
        scen, model_path = _tiny(d)
        la = _load()
        mem = []
        t0 = time.perf_counter()
        with Engine("local", workers=2) as eng:
            for k in range(4):
                spec = parse_spec({"batch": {"name": f"mem{k}", "methods": METHODS},
                                   "model": {"file": str(model_path)},
                                   "inputs": [{"scenario": str(scen), "first_seed": 1000 * k,
                                               "n_seeds": 40}]}, "bench", d)
                run_batch(spec, d / f"out{k}", engine=eng, progress=False)
                gc.collect()
                mem.append(rss_mb())
        dt = time.perf_counter() - t0
    finally:
        shutil.rmtree(d, ignore_errors=True)
    per = (mem[-1] - mem[0]) / (len(mem) - 1)
    return {"name": "batch: memory left by each finished batch on one engine", "ours_s": dt,
            "baseline": "-", "baseline_s": dt, "target": "< 0.5 MB a batch of 40",
            "met": per < 0.5, "rss_after_each_mb": mem, "growth_per_batch_mb": per,
            "load_avg": [la, _load()]}


def _complete(out: Path) -> int:
    """Recording folders in place under ``out`` (pathlib's ``*`` also matches the hidden
    temporary sibling of :func:`pocketnav.csvio.atomic_dir`, whose manifest is written just
    before it is moved into place)."""
    return sum(not m.parent.name.startswith(".") for m in out.glob("*/manifest.json"))


def bench_kill_resume() -> dict:
    d = Path(tempfile.mkdtemp(prefix="pn-bench-kill-"))
    try:
        scen, model_path = _tiny(d)
        n = 12
        (d / "spec.toml").write_text(f"""
[batch]
name = "kill"
methods = {json.dumps(METHODS)}
[model]
file = "{model_path}"
[[inputs]]
scenario = "{scen}"
first_seed = 0
n_seeds = {n}
""")
        ref = run_batch(d / "spec.toml", d / "ref", workers=1, progress=False)
        assert ref["counts"]["failed"] == 0
        cmd = [sys.executable, "-c", "from pocketnav.cli import main; raise SystemExit(main())",
               "batch", str(d / "spec.toml"), "--out", str(d / "out"), "--workers", "1",
               "--no-progress"]
        p = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
        t0 = time.perf_counter()
        done_before = 0
        while time.perf_counter() - t0 < 900 and p.poll() is None:
            done_before = _complete(d / "out")
            if done_before >= n // 2:
                break
            time.sleep(0.2)
        os.killpg(p.pid, signal.SIGKILL)
        p.wait()
        done_before = _complete(d / "out")
        doc = run_batch(d / "spec.toml", d / "out", workers=1, progress=False)
        same = (d / "out" / "table.csv").read_bytes() == (d / "ref" / "table.csv").read_bytes()
        counts = doc["counts"]
    finally:
        shutil.rmtree(d, ignore_errors=True)
    ok = same and counts["run"] == n - done_before and counts["reused"] == done_before
    return {"name": "batch: killed half-way (SIGKILL), then restarted", "ours_s": 0.0,
            "baseline": "-", "baseline_s": 0.0,
            "target": "same table.csv as an uninterrupted run; only the unfinished re-run",
            "met": ok, "complete_when_killed": done_before, "counts_after_restart": counts,
            "table_identical": same}


BENCHMARKS = [bench_five_seeds, bench_graph, bench_cluster_start, bench_task_overhead, bench_seed_overhead, bench_scale,
              bench_engine_memory, bench_kill_resume]

if __name__ == "__main__":
    if sys.argv[1:2] == ["--overhead-child"]:  # bench_task_overhead with PN_BENCH_BATCH_BASE
        print(json.dumps(_overhead_runs(int(sys.argv[2])), default=str), flush=True)
        sys.exit(0)
    only = sys.argv[1:]
    for fn in BENCHMARKS:
        if not only or any(k in fn.__name__ for k in only):
            print(json.dumps(fn(), indent=1, default=str), flush=True)
