"""Executors with one interface: ``imap(fn, items)`` yields ``(index, result)`` as work units finish.

``executor.name`` in ``conf/executor/`` picks one:

* ``local`` (default): a process pool with ``executor.workers`` processes (``null`` = all cores); one
  worker runs inline in this process (no pool, easiest to debug).
* ``ray``: Ray tasks; joins the cluster at ``executor.address`` (else ``$RAY_ADDRESS``) when set, else
  starts a local Ray bound to 127.0.0.1 (:class:`RayExecutor`). The function and items must be picklable;
  each task reports one result.

Work functions take one picklable item and return a picklable result; domain errors belong in the
result (a ``skipped`` record), not in an exception, so one bad unit never stops the others. An exception
that escapes is re-raised here with the item's index attached.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import multiprocessing as mp
import os
import signal
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any, Callable, Iterator, Sequence

from .progress import progress


class WorkUnitError(RuntimeError):
    def __init__(self, index: int, item: Any, exc: BaseException):
        super().__init__(f"work unit #{index} ({item!r:.120}) failed: {type(exc).__name__}: {exc}")
        self.index, self.item = index, item


def cpu_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - non-Linux
        return os.cpu_count() or 1


def die_with_parent(parent: int) -> None:
    """Make this (worker) process end when its parent does, however the parent ends (``kill -9`` too):
    Linux's parent-death signal, and a watchdog thread for the case the parent died before it was set."""
    with contextlib.suppress(Exception):
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
    if os.getppid() != parent:
        os._exit(1)

    def watch() -> None:
        while True:
            if os.getppid() != parent:
                os._exit(1)
            time.sleep(1.0)

    threading.Thread(target=watch, name="die-with-parent", daemon=True).start()


def _init_worker(threads: int, parent: int) -> None:
    die_with_parent(parent)
    # One BLAS/torch thread per process: the pool already uses every core.
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[var] = str(threads)
    try:
        # lazy: a worker that never runs torch does not import it
        import torch

        torch.set_num_threads(threads)
    except ImportError:  # pragma: no cover
        pass
    # BLAS libraries the spawn already loaded (before the variables above were set) follow them too: their
    # idle threads spin on every small call while the other workers keep the cores busy
    # lazy: only pool workers need it
    from threadpoolctl import threadpool_limits

    threadpool_limits(threads)


class LocalExecutor:
    name = "local"

    def __init__(self, workers: int | None = None, max_in_flight: int | None = None, recycle: int | None = None):
        self.workers = max(1, int(workers) if workers else cpu_count())
        self.max_in_flight = max_in_flight or 4 * self.workers
        # replace a worker after this many units, so memory a unit leaves behind stays bounded over long
        # runs (the emulate stage's workers grew ~0.1 GB per unit in the paper-profile study)
        self.recycle = recycle

    def imap(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        if self.workers == 1 or len(items) <= 1:
            for i, item in enumerate(items):
                try:
                    yield i, fn(item)
                except Exception as exc:  # noqa: BLE001
                    raise WorkUnitError(i, item, exc) from exc
            return
        ctx = mp.get_context("spawn")  # no forked torch/pybullet state in workers
        with ProcessPoolExecutor(
            self.workers,
            mp_context=ctx,
            initializer=_init_worker,
            initargs=(1, os.getpid()),
            max_tasks_per_child=self.recycle,
        ) as pool:
            pending: dict[Any, int] = {}
            it = iter(enumerate(items))
            exhausted = False
            while True:
                while not exhausted and len(pending) < self.max_in_flight:
                    try:
                        i, item = next(it)
                    except StopIteration:
                        exhausted = True
                        break
                    pending[pool.submit(fn, item)] = i
                if not pending:
                    return
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    i = pending.pop(fut)
                    exc = fut.exception()
                    if exc is not None:
                        raise WorkUnitError(i, items[i], exc) from exc
                    yield i, fut.result()


class RayExecutor:
    """Ray tasks.  ``executor.address`` (a ``ray://`` or ``host:port`` of a running cluster) joins that
    cluster; else ``$RAY_ADDRESS``, when set, is joined and said so; else a local Ray starts with its node
    bound to 127.0.0.1 (nothing listens beyond this machine) and token authentication on
    (``RAY_AUTH_MODE=token`` unless the environment says otherwise).  docs/architecture.md says how to run
    on a real cluster (address, ``RAY_AUTH_TOKEN``)."""

    name = "ray"
    LOCAL_IP = "127.0.0.1"

    def __init__(self, address: str | None = None, num_cpus: int | None = None):
        self.address, self.num_cpus = address, num_cpus

    def init_kwargs(self, env: dict | None = None) -> tuple[dict[str, Any], str]:
        """(the keyword arguments of ``ray.init``, a line saying which cluster is used)."""
        env = os.environ if env is None else env
        kw: dict[str, Any] = dict(include_dashboard=False, log_to_driver=False, configure_logging=False)
        if self.address:
            extra = (
                f" (executor.address wins over $RAY_ADDRESS={env['RAY_ADDRESS']})"
                if env.get("RAY_ADDRESS") not in (None, "", self.address)
                else ""
            )
            return {
                **kw,
                "address": self.address,
            }, f"ray: joining the cluster at executor.address={self.address}{extra}"
        if env.get("RAY_ADDRESS"):
            return {
                **kw,
                "address": env["RAY_ADDRESS"],
            }, f"ray: joining the cluster at $RAY_ADDRESS={env['RAY_ADDRESS']}"
        kw.update(address="local", num_cpus=self.num_cpus or cpu_count(), _node_ip_address=self.LOCAL_IP)
        return kw, f"ray: a local cluster on {self.LOCAL_IP} with {kw['num_cpus']} CPUs"

    def imap(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        # lazy: an optional executor (executor=ray)
        import ray

        if not ray.is_initialized():
            kw, where = self.init_kwargs()
            if kw["address"] == "local":
                os.environ.setdefault("RAY_AUTH_MODE", "token")
            logging.getLogger(__name__).info(where)
            ray.init(**kw)
        remote = ray.remote(num_cpus=1)(fn)
        refs = {remote.remote(item): i for i, item in enumerate(items)}
        while refs:
            done, _ = ray.wait(list(refs), num_returns=1)
            for ref in done:
                i = refs.pop(ref)
                try:
                    result = ray.get(ref)
                except Exception as exc:  # noqa: BLE001
                    raise WorkUnitError(i, items[i], exc) from exc
                yield i, result


def make_executor(cfg: Any) -> LocalExecutor | RayExecutor:
    """The executor named by ``executor.name`` of a typed config (:mod:`bakgrasp.schema`)."""
    sec = cfg.executor
    if sec.name == "ray":
        return RayExecutor(address=sec.address, num_cpus=sec.workers)
    return LocalExecutor(workers=sec.workers, recycle=sec.recycle)


def run_map(
    executor: LocalExecutor | RayExecutor,
    fn: Callable[[Any], Any],
    items: Sequence[Any],
    desc: str = "",
    on_result: Callable[[int, Any], None] | None = None,
    unit: str = "obj",
) -> list[Any]:
    """All results in input order, with a progress bar; ``on_result`` sees each as it finishes."""
    results: list[Any] = [None] * len(items)
    with progress(total=len(items), desc=desc, unit=unit, dynamic_ncols=True, mininterval=0.5) as bar:
        for i, res in executor.imap(fn, items):
            results[i] = res
            if on_result is not None:
                on_result(i, res)
            bar.update(1)
    return results
