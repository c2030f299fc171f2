"""The one timing helper of every benchmark: wall-clock and process-CPU time of a call, and interleaved rounds;
and ``write_rows``, the CSV writer of their results.

``time.perf_counter`` gives the wall time, ``time.process_time`` the CPU time of this process (what a call
costs one core, whatever the machine's load). ``sync`` (e.g. ``torch.cuda.synchronize``) runs before the clock
starts and before it stops, so that asynchronous GPU work is counted. Benchmarks import it as
``from _timing import ...`` (a script's own folder is first on ``sys.path``).
"""

from __future__ import annotations

import csv
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class Timed:
    """One timed call: its return value, wall seconds and process-CPU seconds."""

    result: Any
    wall_s: float
    cpu_s: float

    @property
    def wall_ms(self) -> float:
        return 1e3 * self.wall_s

    @property
    def cpu_ms(self) -> float:
        return 1e3 * self.cpu_s


def timed(fn: Callable[..., Any], *args: Any, sync: Callable[[], Any] | None = None, **kwargs: Any) -> Timed:
    """Call ``fn(*args, **kwargs)`` once and time it."""
    if sync is not None:
        sync()
    cpu, wall = time.process_time(), time.perf_counter()
    result = fn(*args, **kwargs)
    if sync is not None:
        sync()
    return Timed(result, time.perf_counter() - wall, time.process_time() - cpu)


def interleaved(
    fns: Mapping[str, Callable[[], Any]], rounds: int, alternate: bool = False, sync: Callable[[], Any] | None = None
) -> tuple[dict[str, list[float]], dict[str, list[float]]]:
    """Time every callable once per round, in turn, so that all of them see the same load.

    ``alternate`` reverses the order every other round (no callable always runs first). Returns (wall seconds,
    process-CPU seconds): for each name, one value per round.
    """
    wall: dict[str, list[float]] = {name: [] for name in fns}
    cpu: dict[str, list[float]] = {name: [] for name in fns}
    names = list(fns)
    for r in range(rounds):
        for name in names[::-1] if alternate and r % 2 else names:
            t = timed(fns[name], sync=sync)
            wall[name].append(t.wall_s)
            cpu[name].append(t.cpu_s)
    return wall, cpu


def write_rows(rows: list[dict], path: str | Path) -> Path:
    """Write result rows as CSV (the header: every key, in order of first appearance), creating the folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(dict.fromkeys(k for row in rows for k in row)))
        writer.writeheader()
        writer.writerows(rows)
    return path
