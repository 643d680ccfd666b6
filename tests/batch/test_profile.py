"""pocketnav.batch.profile: the critical path and the list schedule of a task graph, and the
engine's per-task CPU record."""

from __future__ import annotations

import pytest

from pocketnav.batch import Engine
from pocketnav.batch.profile import critical_path, list_schedule, predicted


def _g(**spec: tuple[float, list[str], int]) -> dict[str, dict]:
    return {k: {"cpu_s": c, "deps": deps, "priority": p, "order": i}
            for i, (k, (c, deps, p)) in enumerate(spec.items())}


def test_the_critical_path_is_the_longest_chain():
    g = _g(a=(1.0, [], 0), b=(5.0, ["a"], 0), c=(2.0, ["a"], 0), d=(1.0, ["b", "c"], 0),
           e=(6.0, [], 0))
    length, chain = critical_path(g)
    assert length == 7.0 and chain == ["a", "b", "d"]
    assert critical_path({}) == (0.0, [])


def test_the_list_schedule_follows_priority_then_submission_order():
    # two workers; the long task submitted last but of higher priority starts first
    g = _g(s1=(1.0, [], 0), s2=(1.0, [], 0), s3=(1.0, [], 0), big=(4.0, [], 1))
    span, where = list_schedule(g, 2)
    assert where["big"][1] == 0.0 and where["s1"][1] == 0.0
    assert span == 4.0  # s1, s2, s3 one after the other beside big
    # without the priority the long task starts last: 1 + 4
    g["big"]["priority"] = 0
    assert list_schedule(g, 2)[0] == 5.0
    # one worker: the sum, whatever the order
    assert list_schedule(g, 1)[0] == 7.0


def test_a_task_waits_for_every_dependency():
    g = _g(a=(3.0, [], 0), b=(1.0, [], 0), c=(1.0, ["a", "b"], 0))
    span, where = list_schedule(g, 2)
    assert where["c"][1] == 3.0 and span == 4.0
    p = predicted(g, 2)
    assert p["cpu_total_s"] == 5.0 and p["predicted_speedup"] == pytest.approx(5.0 / 4.0)
    with pytest.raises(ValueError, match="cycle"):
        list_schedule(_g(a=(1.0, ["b"], 0), b=(1.0, ["a"], 0)), 2)


def _spin(n: int) -> int:
    return sum(i * i for i in range(n))


def _plus(a: int, b: int) -> int:
    return a + b


def test_a_profiled_engine_records_each_tasks_cpu_and_its_dependencies():
    with Engine("local", workers=1, processes=False, profile=True) as eng:
        a = eng.submit(_spin, 200_000, key="spin/a")
        b = eng.submit(_spin, 10, key="spin/b", priority=1)
        c = eng.submit(_plus, a, b, key="plus/c")
        assert c.result() == _spin(200_000) + _spin(10)
        prof = eng.profile()
        assert eng.profile() == {}  # taken
    assert set(prof) == {"spin/a", "spin/b", "plus/c"}
    assert prof["plus/c"]["deps"] == ["spin/a", "spin/b"] and prof["spin/a"]["deps"] == []
    assert prof["spin/b"]["priority"] == 1 and [prof[k]["order"] for k in prof] == [0, 1, 2]
    assert prof["spin/a"]["cpu_s"] > prof["spin/b"]["cpu_s"] >= 0.0
    assert all(t["stop"] >= t["start"] and t["worker"] for t in prof.values())
    with Engine("local", workers=1, processes=False) as eng, pytest.raises(Exception,
                                                                          match="profile=True"):
        eng.profile()
