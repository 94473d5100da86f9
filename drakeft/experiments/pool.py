"""One pool of worker processes for the runs of both figure groups (issue 14).

Layer: builders (experiments).
"""

from __future__ import annotations

import os
import sys
import time

from drakeft.experiments.dynamic import (
    DynamicExperimentConfig,
    run_dynamic_experiment,
)
from drakeft.experiments.dynamic import validate as validate_dynamic
from drakeft.experiments.kinematic import (
    KinematicExperimentConfig,
    run_kinematic_experiment,
)

__all__ = ["RunPool"]


def _plain(error: Exception) -> Exception:
    """``error`` as a ValueError or RuntimeError with the same message: drakeft's
    error types take more than one argument, which the pool cannot unpickle
    (it would report a broken pool instead of the message)."""
    kind = ValueError if isinstance(error, ValueError) else RuntimeError
    return kind(
        str(error) if kind is ValueError else f"{type(error).__name__}: {error}"
    )


def _dynamic_worker(config: DynamicExperimentConfig):
    try:
        return run_dynamic_experiment(config)
    except Exception as e:  # noqa: BLE001 - re-raised with its message
        raise _plain(e) from None


def _kinematic_worker(config: KinematicExperimentConfig) -> dict:
    try:
        return run_kinematic_experiment(config)
    except Exception as e:  # noqa: BLE001 - re-raised with its message
        raise _plain(e) from None


class RunPool:
    """The runs of both figure groups in one pool of ``jobs`` worker processes.

    The kinematic group alone keeps two processes busy only until its last runs;
    the dynamic group alone runs one after the other. Submitting both groups to
    one pool keeps every process busy until the end. Each run's wall time and
    realtime factor are measured in its own process. Use it as a context
    manager; leaving it on an error (Ctrl-C, SIGTERM, a failed run) stops the
    workers at once::

        with RunPool(2) as pool:
            dyn = pool.submit(dynamic_run_configs(d), kind="dynamic")
            ...
            results = pool.gather(dyn)
    """

    def __init__(self, jobs: int, progress: bool | None = None):
        import multiprocessing
        import threading
        from concurrent.futures import ProcessPoolExecutor

        if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
            raise ValueError(f"jobs must be an integer >= 1, got {jobs!r}")
        # The workers inherit the environment: a multi-threaded OpenBLAS in
        # each would spin on the cores the other workers simulate on (the runs
        # call BLAS only on small matrices). A user's own setting is kept.
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
        self._pool = ProcessPoolExecutor(
            max_workers=jobs, mp_context=multiprocessing.get_context("spawn")
        )
        self._jobs = jobs
        self._futures: list = []
        self._stop = threading.Event()
        self._drawer = None
        if sys.stderr.isatty() if progress is None else progress:
            self._drawer = threading.Thread(target=self._draw, daemon=True)
            self._drawer.start()

    def _draw(self, stream=None) -> None:
        """One live line: runs done, running, wall time (every 0.25 s)."""
        stream = sys.stderr if stream is None else stream
        start = time.perf_counter()
        while True:
            stopped = self._stop.wait(0.25)
            done = sum(f.done() for f in self._futures)
            total = len(self._futures)
            stream.write(
                f"\rreproduce: {done} / {total} runs done, {self._jobs} processes, "
                f"{time.perf_counter() - start:5.1f} s\x1b[K"
            )
            stream.flush()
            if stopped:
                stream.write("\n")
                stream.flush()
                return

    def submit(self, configs: dict, kind: str) -> dict:
        """name -> Future of each run of ``configs`` (``kind``: "kinematic" or
        "dynamic"), queued in the order given."""
        worker = {"kinematic": _kinematic_worker, "dynamic": _dynamic_worker}[kind]
        for config in configs.values():  # fail before any process starts
            if kind == "kinematic":
                config.validate()
            else:
                validate_dynamic(config)
        futures = {name: self._pool.submit(worker, c) for name, c in configs.items()}
        self._futures.extend(futures.values())
        return futures

    @staticmethod
    def gather(futures: dict) -> dict:
        """name -> result, waiting for each run."""
        return {name: f.result() for name, f in futures.items()}

    def __enter__(self) -> RunPool:
        return self

    def __exit__(self, kind, value, traceback) -> None:
        self._stop.set()
        if self._drawer is not None:
            self._drawer.join()
        if kind is not None:
            # Stop the workers now instead of waiting for their runs to end.
            for process in list(getattr(self._pool, "_processes", {}).values()):
                process.terminate()
            self._pool.shutdown(wait=True, cancel_futures=True)
        else:
            self._pool.shutdown(wait=True)
