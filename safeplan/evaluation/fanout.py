"""Fan trials out over local processes or an existing Dask cluster, deterministically.

No scheduler of our own: the standard library's process pool on one machine,
``dask.distributed`` (optional extra ``cluster``) across machines. Results come
back in the order of the parameter list whatever the order of completion, and
every trial seeds itself from its parameters, so local and cluster runs give
identical tables.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any, TextIO

from safeplan.errors import MissingExtraError

__all__ = ["Progress", "run_tasks"]


class Progress:
    """A one-line progress bar with ETA on a stream (stderr by default)."""

    def __init__(self, total: int, desc: str = "", stream: TextIO | None = None) -> None:
        self.total = max(int(total), 1)
        self.desc = desc
        self.stream = stream if stream is not None else sys.stderr
        self.done = 0
        self.start = time.perf_counter()
        self._last = 0.0

    def update(self, n: int = 1) -> None:
        """Count ``n`` finished items and redraw at most 5 times a second."""
        self.done += n
        now = time.perf_counter()
        if now - self._last < 0.2 and self.done < self.total:
            return
        self._last = now
        elapsed = now - self.start
        rate = self.done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        width = 30
        filled = int(width * self.done / self.total)
        bar = "#" * filled + "-" * (width - filled)
        eta_s = f"{eta:6.0f}s" if eta != float("inf") else "     ?s"
        self.stream.write(
            f"\r{self.desc} [{bar}] {self.done}/{self.total} {elapsed:6.0f}s elapsed, ETA {eta_s}"
        )
        if self.done >= self.total:
            self.stream.write("\n")
        self.stream.flush()


def run_tasks(
    fn: Callable[[dict], Any],
    params: Sequence[dict],
    workers: int = 1,
    cluster: str | None = None,
    desc: str = "",
    progress: bool = True,
) -> list[Any]:
    """Run ``fn(p)`` for every ``p`` in ``params``; results in the order of ``params``.

    Args:
        fn: a module-level (importable) function of one parameter dict.
        params: parameter dicts; each must carry everything the trial needs, seed included.
        workers: local processes (1: run in this process).
        cluster: address of a running Dask scheduler (``tcp://host:8786``); overrides
            ``workers``.
        desc: label of the progress bar.
        progress: draw a progress bar on stderr.

    Raises:
        MissingExtraError: ``cluster`` given but dask.distributed is not installed.
    """
    bar = Progress(len(params), desc) if progress else None
    results: list[Any] = [None] * len(params)
    if cluster:
        try:
            from dask.distributed import Client
            from dask.distributed import as_completed as dask_completed
        except ImportError as exc:
            raise MissingExtraError("--cluster", "cluster") from exc
        with Client(cluster) as client:
            futures = client.map(fn, list(params), pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            for fut in dask_completed(futures):
                results[index[fut.key]] = fut.result()
                if bar:
                    bar.update()
        return results
    if workers <= 1:
        for i, p in enumerate(params):
            results[i] = fn(p)
            if bar:
                bar.update()
        return results
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futs = {pool.submit(fn, p): i for i, p in enumerate(params)}
        for fut in as_completed(futs):
            results[futs[fut]] = fut.result()
            if bar:
                bar.update()
    return results
