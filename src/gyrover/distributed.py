"""Scale-out of batched rollouts: chunks of runs, locally or on a Dask cluster.

:func:`run_batch` takes the same arguments as :func:`gyrover.sim.simulate_batch` and
splits the N runs into contiguous index ranges (*chunks*). Each chunk is an ordinary
``simulate_batch(..., engine="numba")`` call on its slice of the per-run inputs, so

* locally (``dask=None``) the chunks run one after another, each using every local core
  (threads over ranges of runs, :func:`gyrover.batch.rollout_numba`), and only per-run
  summaries are kept: memory stays bounded for 10^6 runs;
* with ``dask="tcp://host:8786"`` (or a ``distributed.Client``) every chunk is one Dask
  task; results are gathered and concatenated in index order.

Results do not depend on the chunk size, on the number of workers or on where a chunk
ran: every run is a pure function of its own inputs (initial state, parameters, gains,
reference and its uint64 seed, by default ``seed_for(base_seed, run_index)``), and the
compiled engine treats runs independently. Local and Dask results are equal bit for bit
on the same kind of CPU (numba compiles for the host CPU; workers on other CPU models
may round differently).

Workers must be able to import gyrover and the modules that define the controller's and
the robot's kernels (module-level functions, as everywhere in gyrover). Workers on the
same machine share the on-disk JIT cache (``$GYROVER_CACHE_DIR``).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np

from ._rng import seed_for
from .control.base import Controller
from .engine.spec import BatchResult

__all__ = ["run_batch", "run_chunk", "chunk_ranges", "DEFAULT_CHUNK", "SUMMARY_FIELDS"]

#: Default number of runs per chunk (summaries only: about 0.2 KB per run in flight).
DEFAULT_CHUNK = 20_000
#: Per-run summary fields of :class:`gyrover.sim.BatchResult`.
SUMMARY_FIELDS: tuple[str, ...] = (
    "final_state", "fell", "t_fall", "max_abs_lean_error", "min_distance", "time_to_goal",
    "final_input", "reason", "t_end",
)
#: Keyword arguments of :func:`gyrover.sim.make_batch_spec` that may hold one row per run.
PER_RUN_KEYS: tuple[str, ...] = ("plant_params", "ctrl_params", "gains", "ref", "hw_params")


def chunk_ranges(n: int, chunk_size: int) -> list[tuple[int, int]]:
    """Contiguous ``(start, stop)`` index ranges covering ``range(n)``."""
    if chunk_size < 1:
        raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
    return [(i, min(n, i + chunk_size)) for i in range(0, n, chunk_size)]


def _slice_kwargs(kwargs: dict, n: int, i: int, j: int) -> dict:
    out = dict(kwargs)
    for k in PER_RUN_KEYS:
        v = kwargs.get(k)
        if v is None:
            continue
        a = np.asarray(v)
        if a.ndim == 2 and a.shape[0] == n:
            out[k] = np.ascontiguousarray(a[i:j])
    return out


def run_chunk(controller: Controller, s0: np.ndarray, seeds: np.ndarray,
              kwargs: dict) -> dict[str, Any]:
    """Run one chunk with the compiled engine and return its summaries (and trajectory).

    This is the unit of work sent to a Dask worker; it is an ordinary module-level
    function so that it pickles by reference.
    """
    from .engine import simulate_batch

    r = simulate_batch(controller, s0, engine="numba", seeds=seeds, **kwargs)
    out = {f: getattr(r, f) for f in SUMMARY_FIELDS}
    out["trajectory"] = r.trajectory
    out["t"] = r.t
    return out


def _concat(parts: list[dict]) -> BatchResult:
    fields = {f: np.concatenate([p[f] for p in parts]) for f in SUMMARY_FIELDS}
    traj = t = None
    if parts and parts[0]["trajectory"] is not None:
        m = max(p["trajectory"].shape[0] for p in parts)
        padded = []
        for p in parts:
            tr = p["trajectory"]
            if tr.shape[0] < m:
                tr = np.concatenate([tr, np.full((m - tr.shape[0],) + tr.shape[1:], np.nan)])
            padded.append(tr)
        traj = np.concatenate(padded, axis=1)
        t = max((p["t"] for p in parts), key=len)
    return BatchResult(**fields, trajectory=traj, t=t)


def _progress(total: int, description: str, enabled: bool):
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TimeElapsedColumn(), TimeRemainingColumn(),
                    console=Console(stderr=True), disable=not enabled, transient=False)


def _client(dask):
    from distributed import Client

    if isinstance(dask, Client):
        return dask, False
    return Client(dask, set_as_default=False, timeout="10s"), True


def run_batch(
    controller: Controller,
    s0: np.ndarray,
    *,
    dask: Any = None,
    chunk_size: int | None = None,
    seeds: np.ndarray | None = None,
    base_seed: int = 0,
    progress: bool = False,
    description: str = "runs",
    **kwargs: Any,
) -> BatchResult:
    """Run N closed loops in chunks, locally on all cores or on a Dask cluster.

    Parameters
    ----------
    controller : Controller
        The control law (see :func:`gyrover.control.get_controller`).
    s0 : array, shape (N, 8) or (N, n_state)
        Initial states.
    dask : str or distributed.Client, optional
        Scheduler address (``"tcp://127.0.0.1:8786"``) or a connected client. None: run
        locally (every core, through numba threads).
    chunk_size : int, optional
        Runs per chunk (default :data:`DEFAULT_CHUNK`; with Dask, at least enough chunks
        to give each worker thread a few).
    seeds : array of uint64, shape (N,), optional
        Per-run seeds; default ``seed_for(base_seed, arange(N))``.
    base_seed : int
        Base seed when ``seeds`` is not given.
    progress : bool
        Show a rich progress bar (on stderr) advanced per finished chunk.
    description : str
        Label of the progress bar.
    **kwargs
        Everything else :func:`gyrover.sim.simulate_batch` takes (``plant_params``,
        ``gains``, ``ref``, ``duration``, ``distance``, ...). Per-run arrays of shape
        (N, k) are sliced per chunk. ``record_period`` gives decimated trajectories
        (memory: ``T x N x 11`` floats).

    Returns
    -------
    BatchResult
        Per-run summaries in run order (``trajectory`` only with ``record_period``),
        identical whatever the chunking and wherever the chunks ran.
    """
    s0 = np.atleast_2d(np.asarray(s0, dtype=float))
    n = s0.shape[0]
    if kwargs.get("engine", "numba") != "numba":
        raise ValueError("run_batch always uses the compiled engine")
    kwargs.pop("engine", None)
    if seeds is None:
        seeds = seed_for(base_seed, np.arange(n))
    seeds = np.array(np.broadcast_to(np.asarray(seeds, dtype=np.uint64), (n,)))
    client = owned = None
    if dask is not None:
        client, owned = _client(dask)
    try:
        if chunk_size is None:
            chunk_size = DEFAULT_CHUNK
            if client is not None:
                nthreads = max(1, sum(client.nthreads().values()))
                chunk_size = max(1, min(DEFAULT_CHUNK, math.ceil(n / (4 * nthreads))))
        ranges = chunk_ranges(n, int(chunk_size)) if n else []
        parts: list[dict | None] = [None] * len(ranges)
        with _progress(n, description, progress) as bar:
            task = bar.add_task(description, total=n)
            if client is None:
                for c, (i, j) in enumerate(ranges):
                    parts[c] = run_chunk(controller, s0[i:j], seeds[i:j],
                                         _slice_kwargs(kwargs, n, i, j))
                    bar.advance(task, j - i)
            else:
                for c, part in _dask_chunks(client, controller, s0, seeds, kwargs, ranges):
                    parts[c] = part
                    bar.advance(task, ranges[c][1] - ranges[c][0])
    finally:
        if owned:
            client.close()
    if not parts:
        return BatchResult(np.zeros((0, s0.shape[1])), np.zeros(0, bool), *(np.zeros(0),) * 4,
                           np.zeros((0, 2)), np.zeros(0, dtype="<U10"), np.zeros(0))
    return _concat(parts)  # type: ignore[arg-type]


def _dask_chunks(client, controller, s0, seeds, kwargs, ranges) -> Iterator[tuple[int, dict]]:
    from distributed import as_completed

    n = s0.shape[0]
    futs = {}
    for c, (i, j) in enumerate(ranges):
        f = client.submit(run_chunk, controller, s0[i:j], seeds[i:j],
                          _slice_kwargs(kwargs, n, i, j), pure=False)
        futs[f] = c
    try:
        # the client is not the default one (set_as_default=False): as_completed must be
        # given its loop, or it looks for a default client and finds none
        for f in as_completed(futs, loop=client.loop):
            yield futs[f], f.result()
    finally:
        for f in futs:
            f.release()
