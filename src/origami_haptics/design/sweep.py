"""Running many design evaluations on Dask, with results streamed to Parquet.

:class:`~origami_haptics.design.store.ResultStore` (re-exported here) is a folder of Parquet part files, one per
finished chunk, each written to a temporary name, flushed and renamed into place (a reader never sees half a part). The client writes a part when the chunk's future
completes, so a worker that dies mid-chunk loses nothing: the scheduler re-runs the chunk elsewhere and its rows
are written once. Re-running a sweep reads the design ids already in the store and submits only the others, so an
interrupted sweep resumes where it stopped.

:class:`DesignRunner` owns the Dask client: a ``dask.distributed.LocalCluster`` on this machine (one
single-threaded worker process per core, bound to 127.0.0.1, no dashboard) unless a scheduler address is given.
Chunks are sized to about ``chunk_seconds`` of work from the time of the first feasible design, evaluated on the
client after the compiled kernels are loaded there (so that the one-off load is not timed; its row is kept), and
shrink towards the end of a run
(:func:`guided_chunks`) so that the workers finish together. LocalCluster workers run with one thread per numeric
library (``_WORKER_ENV``) and load the compiled kernels when the runner starts (``_warm_worker``), not in their
first task.
"""

from __future__ import annotations

import hashlib
import math
import os
import sys
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable

from origami_haptics.design.evaluate import evaluate_chunk, evaluate_design
from origami_haptics.design.space import design_id
from origami_haptics.design.store import ResultStore, computed_keys
from origami_haptics.errors import ClusterError, InputError

if TYPE_CHECKING:
    from origami_haptics.design.space import DesignSpace

__all__ = ["ResultStore", "DesignRunner", "SweepSummary", "run_sweep", "guided_chunks", "computed_keys",
           "check_scheduler"]

#: Environment of LocalCluster worker processes: one thread per library in each (single-threaded) worker, so that
#: n workers on n cores never oversubscribe them (the kernels are serial; BLAS or numba thread pools would only
#: compete with the other workers).
_WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def check_scheduler(address: str) -> str:
    """A scheduler address ``[tcp://]HOST:PORT`` checked (port an integer in 1..65535); returned with ``tcp://``.

    Parameters
    ----------
    address : str

    Returns
    -------
    str

    Raises
    ------
    InputError
        Naming the address and what is wrong with it.
    """
    a = str(address).strip()
    rest = a.split("://", 1)[1] if "://" in a else a
    scheme = a.split("://", 1)[0] if "://" in a else "tcp"
    host, sep, port = rest.rpartition(":")
    if scheme not in ("tcp", "tls", "inproc", "ucx", "ws", "wss"):
        raise InputError(f"scheduler address {address!r}: unknown protocol {scheme!r} (give tcp://HOST:PORT)")
    if scheme == "inproc":
        return a
    if not sep or not host:
        raise InputError(f"scheduler address {address!r} must be HOST:PORT (e.g. tcp://127.0.0.1:8786)")
    if not port.isdigit() or not 1 <= int(port) <= 65535:
        raise InputError(f"scheduler address {address!r}: port {port!r} must be an integer in 1..65535")
    return f"{scheme}://{rest}"


def _lost(exc: BaseException, where: str, store: "ResultStore") -> ClusterError:
    n = len(store.done_ids())
    why = " ".join(str(exc).split())[:100] or "no message"
    return ClusterError(f"lost the Dask scheduler {where} ({type(exc).__name__}: {why}); "
                        f"{n:,} designs are stored in {store.path}: re-run the same command to resume")


def _warm_worker() -> bool:
    """Load every compiled kernel a design evaluation uses (from numba's cache) by evaluating the paper's design
    on a tiny grid; run once per worker when the runner starts."""
    import dataclasses

    from origami_haptics.design.requirement import Requirement
    from origami_haptics.design.space import DesignSpace

    req = Requirement(rotation_deg=30.0, step_mm=4.0, coarse_step_mm=8.0, theta_step_deg=15.0, verify_faces=2,
                      bounds_mm=((-16.0, 16.0), (-16.0, 16.0), (-40.0, -8.0)))
    sp = dataclasses.replace(DesignSpace.default(), requirement=req)
    evaluate_chunk(sp, [sp.paper_values()])
    return True


def guided_chunks(items: list[Any], size: int, workers: int) -> list[list[Any]]:
    """Split ``items`` into tasks of at most ``size``, shrinking towards the end (guided self-scheduling: each task
    takes 1/(2 workers) of what is left, capped at ``size``), so that the last tasks are short and no worker idles
    long while another finishes a big one.

    Parameters
    ----------
    items : list
        The work, in order.
    size : int
        Largest task (≥ 1).
    workers : int
        Workers that share the tasks (≥ 1).

    Returns
    -------
    list of list
        The tasks, in order; their concatenation is ``items``.
    """
    out, k, n = [], 0, len(items)
    while k < n:
        m = max(1, min(size, math.ceil((n - k) / (2 * max(workers, 1)))))
        out.append(items[k:k + m])
        k += m
    return out


@dataclass(frozen=True)
class SweepSummary:
    """What a run did: designs asked for, skipped (already stored), evaluated now, wall-clock [s], rate [1/s].

    Attributes
    ----------
    requested, skipped, evaluated : int
        Designs asked for, found in the store, and evaluated now.
    seconds : float
        Wall-clock time of the run [s].
    workers : int
        The most Dask workers seen during the run (0 when every design ran on the client).
    chunk_size : int
        Designs per task (the largest).
    unfinished : int
        Designs left unevaluated because the run's time budget ran out (0 otherwise; re-running resumes them).
    workers_at_end : int or None
        Workers left when the run ended (fewer than ``workers``, the most seen, when some were lost).
    """

    requested: int
    skipped: int
    evaluated: int
    seconds: float
    workers: int
    chunk_size: int
    unfinished: int = 0
    workers_at_end: int | None = None

    @property
    def designs_per_second(self) -> float:
        """Designs evaluated per second of wall-clock [1/s]; NaN when no time elapsed."""
        return self.evaluated / self.seconds if self.seconds > 0 else math.nan

    def to_dict(self) -> dict[str, Any]:
        """The summary as plain data.

        Returns
        -------
        dict
            The fields by name (``seconds`` [s], the others counts) and ``designs_per_second`` [1/s].
        """
        return {"requested": self.requested, "skipped": self.skipped, "evaluated": self.evaluated,
                "seconds": self.seconds, "workers": self.workers, "chunk_size": self.chunk_size,
                "unfinished": self.unfinished, "designs_per_second": self.designs_per_second,
                "workers_at_end": self.workers_at_end}


class DesignRunner:
    """Evaluates designs of one space on a Dask cluster and streams the rows into a :class:`ResultStore`.

    Parameters
    ----------
    space : DesignSpace
        The space of the designs (scattered to every worker).
    store : ResultStore
        Where the rows go (and are read back from).
    scheduler : str, optional
        Address of a running scheduler (``tcp://host:port``); default: start a LocalCluster.
    n_workers : int, optional
        Workers of the LocalCluster (default: the machine's cores).
    processes : bool
        LocalCluster workers as processes (default) or threads (the kernels release the GIL).
    chunk_seconds : float
        Target duration of one task [s].
    chunk_size : int, optional
        Designs per task (overrides ``chunk_seconds``); the last tasks of a run are smaller
        (:func:`guided_chunks`).
    progress : bool
        Show a progress bar (designs and designs/s) on standard error.
    connect_timeout : float
        How long to try to reach ``scheduler`` [s] before the run fails with a ClusterError.
    """

    def __init__(self, space: "DesignSpace", store: ResultStore, *, scheduler: str | None = None,
                 n_workers: int | None = None, processes: bool = True, chunk_seconds: float = 3.0,
                 chunk_size: int | None = None, progress: bool = True, connect_timeout: float = 30.0) -> None:
        if not (math.isfinite(connect_timeout) and connect_timeout > 0):
            raise InputError(f"connect_timeout must be a finite number > 0 s, got {connect_timeout}")
        self.connect_timeout = float(connect_timeout)
        if not (math.isfinite(chunk_seconds) and chunk_seconds > 0):
            raise InputError(f"chunk_seconds must be a finite number > 0 s, got {chunk_seconds}")
        if chunk_size is not None and (isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1):
            raise InputError(f"chunk_size must be a positive integer, got {chunk_size!r}")
        if n_workers is not None and (isinstance(n_workers, bool) or not isinstance(n_workers, int) or n_workers < 1):
            raise InputError(f"workers must be an integer >= 1, got {n_workers!r}")
        if scheduler is not None:
            scheduler = check_scheduler(scheduler)
        self.space, self.store = space, store
        self.scheduler, self.n_workers, self.processes = scheduler, n_workers, processes
        self.chunk_seconds, self.chunk_size, self.progress = chunk_seconds, chunk_size, progress
        self._client = self._cluster = None
        self._space_future = None
        self._auto_size: int | None = None  # designs per task, from the first timed design (then kept)
        self.sizing_seconds: float | None = None  # wall-clock of the design that sized the tasks [s], kernels loaded
        self._most_workers = 0  # the most workers seen during a run (a worker lost mid-run is still counted)

    # -- cluster
    def __enter__(self) -> "DesignRunner":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def client(self):  # noqa: ANN201 - a distributed.Client
        """The Dask client, started on first use (a LocalCluster unless ``scheduler`` is given)."""
        if self._client is None:
            from distributed import Client, LocalCluster

            if self.scheduler:
                import logging

                # a lost scheduler is said in one line (ClusterError); distributed's own "failed to reconnect" log
                # line would be a second, less clear one
                for name in ("distributed.client", "distributed.batched"):
                    logging.getLogger(name).setLevel(logging.CRITICAL)
                try:
                    self._client = Client(self.scheduler, timeout=f"{self.connect_timeout}s")
                except (OSError, TimeoutError) as exc:
                    raise ClusterError(f"cannot reach the Dask scheduler {self.scheduler} "
                                       f"({type(exc).__name__}: {' '.join(str(exc).split())[:100]})") from None
            else:
                n = self.n_workers or os.cpu_count() or 1
                kw = {"env": dict(_WORKER_ENV)} if self.processes else {}
                try:  # tcp on loopback also for thread workers (whose default, inproc, refuses a host)
                    self._cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=self.processes,
                                                 host="127.0.0.1", protocol="tcp", dashboard_address=None,
                                                 silence_logs=40, **kw)
                except (RuntimeError, OSError, TimeoutError) as exc:
                    raise ClusterError(f"cannot start a local Dask cluster of {n} workers ({exc})") from None
                self._client = Client(self._cluster)
            # hash=False: a key of its own, not the space's content hash. With the content hash a runner started
            # right after a stopped one (the same space, a new client) scattered under the key the scheduler was
            # still releasing for the old client, and its tasks were cancelled for "lost dependencies" (fresh-clone
            # CI: test_time_budget_stops_and_the_rerun_resumes, twice)
            self._space_future = self._client.scatter(self.space, broadcast=True, hash=False)
            # every worker loads the compiled kernels (numba's disk cache) now, in parallel, not in its first task
            self._client.run(_warm_worker)
        return self._client

    def workers(self) -> int:
        """Number of workers of the cluster (starts the client if needed).

        Returns
        -------
        int
            Workers the scheduler knows.
        """
        n = len(self.client.scheduler_info()["workers"])
        self._most_workers = max(self._most_workers, n)
        return n

    def close(self) -> None:
        """Close the client and the LocalCluster this runner started (a later use starts them again)."""
        try:
            if self._client is not None:
                self._client.close(timeout=10)
            if self._cluster is not None:
                self._cluster.close(timeout=10)
        except (OSError, TimeoutError, RuntimeError):  # a scheduler already gone: nothing left to close
            pass
        self._client = self._cluster = None

    # -- work
    def evaluate(self, designs: Iterable[dict[str, float]], *, desc: str = "designs",
                 max_seconds: float | None = None) -> tuple[list[dict[str, Any]], SweepSummary]:
        """Rows for ``designs`` (in their order): stored ones read back, the others evaluated and stored.

        Parameters
        ----------
        designs : iterable of dict of str to float
            {name: value} of each design's free parameters, in their SI units.
        desc : str
            Label of the progress bar.
        max_seconds : float, optional
            Time budget [s]: when it runs out the tasks not yet finished are cancelled (what finished is stored;
            re-running resumes the rest) and ``summary.unfinished`` counts the designs left.

        Returns
        -------
        rows : list of dict
            One result row per design, in order (only the evaluated ones when the budget ran out).
        summary : SweepSummary
            What the call did.

        Raises
        ------
        RuntimeError
            A design has no stored row after a run that was not stopped by its time budget.
        """
        if max_seconds is not None and not (math.isfinite(max_seconds) and max_seconds > 0):
            raise InputError(f"max_seconds must be a finite number > 0 s, got {max_seconds}")
        from tqdm import tqdm

        t0 = time.perf_counter()
        designs = list(designs)
        ids = [design_id(v) for v in designs]
        todo, seen = [], set(self.store.done_ids())
        for i, v in zip(ids, designs):
            if i not in seen:
                todo.append(v)
                seen.add(i)
        skipped = len(designs) - len(todo)
        size = self.chunk_size or self._auto_size or 1
        bar = tqdm(total=len(designs), initial=skipped, unit="design", desc=desc, file=sys.stderr,
                   disable=not self.progress, smoothing=0.1)
        evaluated = 0
        if todo and self.scheduler:
            try:
                self.client  # noqa: B018 - an unreachable scheduler is said before any design is evaluated
            except (OSError, TimeoutError) as exc:  # lost while the workers loaded the kernels
                raise _lost(exc, f"at {self.scheduler}", self.store) from None
        try:
            if todo and self.chunk_size is None and self._auto_size is None:
                # designs on the client time one for the chunk size. The compiled kernels are loaded first (as
                # every worker does when the runner starts), so that no timed design includes that one-off cost;
                # an infeasible design is refused in microseconds, so the time kept is that of the first feasible
                # one (of up to 5 tried); their rows are kept
                _warm_worker()
                per = None
                for _ in range(min(5, len(todo))):
                    t1 = time.perf_counter()
                    first = evaluate_design(self.space, todo[0])
                    dt = max(time.perf_counter() - t1, 1e-3)
                    self.store.write([first], "client")
                    todo = todo[1:]
                    evaluated += 1
                    bar.update(1)
                    if first["status"] == "ok":
                        per = dt
                        break
                self.sizing_seconds = per
                size = self._auto_size = max(1, min(500, int(round(self.chunk_seconds / (per or 1.0)))))
            if todo:
                evaluated += self._submit(todo, size, bar, t0, max_seconds)
        finally:
            bar.close()
        df = self.store.load()
        by_id = {r["design_id"]: r for r in df.to_dict("records")} if len(df) else {}
        try:
            now = self.workers() if self._client is not None else 0
        except (OSError, TimeoutError):
            now = 0
        missing = [i for i in ids if i not in by_id]
        summary = SweepSummary(requested=len(designs), skipped=skipped, evaluated=evaluated,
                               seconds=time.perf_counter() - t0, workers=max(self._most_workers, now), chunk_size=size,
                               unfinished=len(set(missing)), workers_at_end=now)
        stopped = max_seconds is not None and summary.seconds > max_seconds
        if missing and not stopped:
            raise RuntimeError(f"{len(missing)} design(s) have no stored row after the run (first: {missing[0]})")
        return [by_id[i] for i in ids if i in by_id], summary

    def _submit(self, todo: list[dict[str, float]], size: int, bar: Any, t0: float, max_seconds: float | None) -> int:
        """Run ``todo`` on the cluster in guided chunks, storing each finished chunk; returns the designs evaluated.
        A lost scheduler raises :class:`~origami_haptics.errors.ClusterError` (one line; what finished is stored)."""
        from distributed import as_completed

        evaluated = 0
        where = f"at {self.scheduler}" if self.scheduler else "of the local cluster"
        try:
            client = self.client
            chunks = guided_chunks(todo, size, self.workers())
            futures = []
            # the keys carry this submission's own token: a run resumed on an external scheduler right after a
            # stopped one would otherwise submit the same keys as the cancelled tasks still being released there,
            # and the scheduler cancelled the new ones with the old ones' lost dependencies (the old client's space)
            run = uuid.uuid4().hex[:8]
            for c in chunks:
                key = f"design-chunk-{run}-" + hashlib.sha1("".join(design_id(v) for v in c).encode()).hexdigest()[:16]
                futures.append(client.submit(evaluate_chunk, self._space_future, c, key=key, retries=3, pure=False))
            ac = as_completed(futures)
            for fut in ac:
                rows = fut.result()
                self.store.write(rows, fut.key.split("-")[-1])
                evaluated += len(rows)
                bar.update(len(rows))
                fut.release()
                if evaluated % 8 == 0:
                    self.workers()  # the most workers seen, for a truthful summary after one is lost
                if max_seconds is not None and time.perf_counter() - t0 > max_seconds:
                    client.cancel([f for f in futures if not f.done()])
                    ac.clear()
                    break
        except ClusterError:
            raise
        except (OSError, TimeoutError) as exc:  # CommClosedError is an OSError
            raise _lost(exc, where, self.store) from None
        except Exception as exc:  # noqa: BLE001 - a cancelled future after the scheduler went away
            if type(exc).__name__ in ("CancelledError", "FutureCancelledError"):
                raise _lost(exc, where, self.store) from None
            raise
        return evaluated


def run_sweep(space: "DesignSpace", out: str | Path, *, designs: list[dict[str, float]] | None = None,
              **runner_kw: Any) -> SweepSummary:
    """Sweep ``space`` (its sampling, the paper's design first, or the given ``designs``) into the store ``out``.

    Keyword arguments go to :class:`DesignRunner` (``scheduler``, ``n_workers``, ``processes``, ``chunk_seconds``,
    ``chunk_size``, ``progress``). Designs already in ``out`` are skipped (resume).

    Parameters
    ----------
    space : DesignSpace
        The space to sweep.
    out : str or Path
        Results folder (a :class:`ResultStore`).
    designs : list of dict of str to float, optional
        {name: value} of each design [SI units] (default: :meth:`DesignSpace.sample`).
    **runner_kw
        Keyword arguments of :class:`DesignRunner`.

    Returns
    -------
    SweepSummary
        What the sweep did.
    """
    runner = DesignRunner(space, None, **runner_kw)  # type: ignore[arg-type] - checks the options before any file
    runner.store = ResultStore(out, space)
    todo = space.sample() if designs is None else designs
    runner.store.note(asked=len({design_id(v) for v in todo}))
    with runner:
        _, summary = runner.evaluate(todo, desc="sweep")
    return summary
