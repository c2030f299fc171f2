"""The benchmarks' one timing helper (benchmarks/_timing.py): call order, results and bookkeeping (no timing
assertions: the values depend on the machine's load)."""

from __future__ import annotations

import sys

from conftest import REPO

sys.path.insert(0, str(REPO / "benchmarks"))
from _timing import interleaved, timed, write_rows  # noqa: E402


def test_timed_returns_the_result_and_syncs_around_the_call():
    events = []
    t = timed(lambda a, b=0: events.append("call") or a + b, 2, b=3, sync=lambda: events.append("sync"))
    assert t.result == 5 and events == ["sync", "call", "sync"]
    assert t.wall_s >= 0 and t.cpu_s >= 0 and t.wall_ms == 1e3 * t.wall_s


def test_interleaved_runs_every_callable_once_per_round_alternating_the_order():
    order = []
    fns = {name: (lambda name=name: order.append(name)) for name in "abc"}
    wall, cpu = interleaved(fns, rounds=3, alternate=True)
    assert order == list("abccbaabc")
    assert {k: len(v) for k, v in wall.items()} == {"a": 3, "b": 3, "c": 3} == {k: len(v) for k, v in cpu.items()}
    order.clear()
    interleaved(fns, rounds=2)
    assert order == list("abcabc")


def test_write_rows_creates_the_folder_and_heads_every_key_in_order(tmp_path):
    import csv

    out = write_rows([{"a": 1, "b": 2}, {"a": 3, "c": 4}], tmp_path / "new" / "rows.csv")
    assert out == tmp_path / "new" / "rows.csv"
    with out.open() as fh:
        assert list(csv.DictReader(fh)) == [{"a": "1", "b": "2", "c": ""}, {"a": "3", "b": "", "c": "4"}]
