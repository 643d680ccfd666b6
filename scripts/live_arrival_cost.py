"""What the live arrival checks of issue 14 cost per batch (``docs/service.md`` "Validation").

The 5-minute IPIN 2023 logfile ``Trial51_repetition02`` cut into 1 s batches
(``logfile_batches``); in one process, five rounds, alternately:

- ``check_lines`` on every batch (the split, the numbers and every rule on a line's own values),
  and the same with ``arrival_values`` (the value rules added for issue 14) replaced by a no-op;
- ``check_order`` (the time order within a type, against the lines held) on every batch, the
  batches going through a reorder buffer as the tracker's do.

Prints the CPU per batch (``time.thread_time``, ms) of each round and the medians as JSON, and
the lines the checks refuse in the 38 IPIN 2023 logfiles, each checked as one batch
(``refused``: none expected; the two rules the live check asks on more lines than the batch
reader, an iBeacon's MinorID on every line and the SensorTs order of PRES and AHRS, included).

    PYTHONPATH=src OMP_NUM_THREADS=1 python scripts/live_arrival_cost.py
"""

from __future__ import annotations

import json
import statistics
import time
from pathlib import Path

import pocketnav.live.records as rec
from pocketnav.errors import InputError
from pocketnav.live.records import ORDER, ReorderBuffer, check_lines, check_order
from pocketnav.readers.getsensordata_site import decode_text
from pocketnav.service.replay import logfile_batches

LOG = (Path(__file__).resolve().parent.parent / ".." / "shared" / "data" / "ipin2023" / "logfiles"
       / "IPIN2023_T3_TrainingTrial51_repetition02.txt")


def _check_lines_ms(texts: list[str], values: bool) -> float:
    real = rec.arrival_values
    if not values:
        rec.arrival_values = lambda *a, **k: None
    try:
        t0 = time.thread_time()
        for i, text in enumerate(texts):
            check_lines(text, f"batch {i + 1}", 7)
        return (time.thread_time() - t0) / len(texts) * 1e3
    finally:
        rec.arrival_values = real


def _check_order_ms(texts: list[str]) -> float:
    buf, last = ReorderBuffer(), {}
    total = 0.0
    for i, text in enumerate(texts):
        c = check_lines(text, f"batch {i + 1}", 7)
        t0 = time.thread_time()
        check_order(c, buf, last, f"batch {i + 1}")
        total += time.thread_time() - t0
        buf.add(c.timed)
        for _, line in buf.release():
            spec = ORDER.get(line[0][0])
            if spec is not None:
                last[line[0][0]] = (line[1][spec[0]],)
    return total / len(texts) * 1e3


def _refused() -> dict[str, str]:
    """Each IPIN 2023 logfile through ``check_lines`` and ``check_order`` as one batch: the
    message of each one refused."""
    out = {}
    for p in sorted(LOG.parent.glob("*.txt")):
        try:
            c = check_lines(decode_text(p.read_bytes()), p.name)
            check_order(c, ReorderBuffer(), {}, p.name)
        except InputError as exc:
            out[p.name] = str(exc)
    return out


def main() -> None:
    texts = [text for _, text in logfile_batches(LOG, 1.0)]
    out: dict[str, list[float]] = {"check_lines_ms": [], "check_lines_without_values_ms": [],
                                   "check_order_ms": []}
    for r in range(5):
        for values in ((True, False) if r % 2 == 0 else (False, True)):
            key = "check_lines_ms" if values else "check_lines_without_values_ms"
            out[key].append(_check_lines_ms(texts, values))
        out["check_order_ms"].append(_check_order_ms(texts))
    print(json.dumps({"batches": len(texts), "rounds": out,
                      "median": {k: statistics.median(v) for k, v in out.items()},
                      "logfiles": len(list(LOG.parent.glob("*.txt"))), "refused": _refused()}))


if __name__ == "__main__":
    main()
