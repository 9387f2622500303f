"""Where a sweep's jobs run: in this process, on a pool of spawned processes, or on Ray."""

from __future__ import annotations

import os
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Callable

from ..errors import SceneError

BACKENDS = ("process", "ray", "serial")


class _Backend:
    """Runs a job somewhere (the sweep's work function: a batch of checks or one variant's solve) and hands
    back a Future of its result."""

    def submit(self, job: dict) -> Future: ...  # pragma: no cover

    def close(self) -> None:
        pass


class _Serial(_Backend):
    def __init__(self, work: Callable[[dict], Any]):
        self.work = work

    def submit(self, job):
        f: Future = Future()
        f.set_result(self.work(job))
        return f


class _Processes(_Backend):
    def __init__(self, workers: int, work: Callable[[dict], Any]):
        self.work = work
        import multiprocessing

        # One BLAS/OpenMP thread per worker: the workers are the parallelism. Spawned children read the
        # environment at start-up, so set it around the pool's creation only.
        self._saved = {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
        for k, v in self._saved.items():
            if v is None:
                os.environ[k] = "1"
        # spawn, not fork: the parent may hold threads (the CLI's live display, BLAS pools) that a forked
        # child would inherit half-way. The price is Python's rule for spawned pools: a script that starts
        # a sweep must guard its top level with `if __name__ == "__main__":`.
        self.context = multiprocessing.get_context("spawn")
        self.workers = workers
        self.pool = ProcessPoolExecutor(max_workers=workers, mp_context=self.context)

    def submit(self, job):
        try:
            return self.pool.submit(self.work, job)
        except BrokenProcessPool:  # a worker died (a crash, out of memory): a fresh pool for the rest
            self.pool.shutdown(wait=False, cancel_futures=True)
            self.pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=self.context)
            return self.pool.submit(self.work, job)

    def close(self):
        self.pool.shutdown(wait=True, cancel_futures=True)
        for k, v in self._saved.items():
            if v is None:
                os.environ.pop(k, None)


class _Ray(_Backend):
    def __init__(self, workers: int, work: Callable[[dict], Any]):
        try:
            import ray
        except ImportError:
            raise SceneError("--backend", "ray installed (pip install 'spacetime-motion[sweep]')", "ray") from None
        self.ray = ray
        self.started = False
        if not ray.is_initialized():
            address = os.environ.get("RAY_ADDRESS")
            if address:
                ray.init(address=address, log_to_driver=False)
            else:
                ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
            self.started = True
        self.remote = ray.remote(num_cpus=1)(work)

    def submit(self, job):
        return self.remote.remote(job).future()

    def close(self):
        if self.started:
            self.ray.shutdown()


def _backend(name: str, workers: int, work: Callable[[dict], Any]) -> _Backend:
    """The backend ``name`` running ``work`` (a picklable, importable function for the process and Ray
    backends) on ``workers`` workers."""
    if name == "serial":
        return _Serial(work)
    if name == "process":
        return _Processes(workers, work)
    if name == "ray":
        return _Ray(workers, work)
    raise SceneError("--backend", f"one of {', '.join(BACKENDS)}", name)
