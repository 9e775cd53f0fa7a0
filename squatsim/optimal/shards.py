"""A bank's rises in parallel: its shards as jobs of the project's one runner
(:func:`plumbing.parallel.run_jobs`), in local processes or as Ray tasks.

A bank solver (:func:`~squatsim.optimal.reference.solve_bank`,
:func:`~squatsim.optimal.noisy_reference.solve_noisy_bank`) takes ``shard`` of ``shards``: every
``shards``-th draw, each rise in its own file, finished ones skipped. So ``workers`` shards run
side by side on one folder, and a re-run with any number of workers resumes.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from pathlib import Path

from plumbing.parallel import BACKENDS, run_jobs, worker_init


def _quiet(message: str) -> None:
    """A worker's log when the caller wants none (module level: it pickles)."""


def _one_shard(solve: Callable[..., object], out: str, n: int, kwargs: dict,
               shards: int, shard: int) -> int:
    """Shard ``shard`` of ``shards``: the rises it solved (a worker's job)."""
    solve(out, n, shard=shard, shards=shards, **kwargs)
    return shard


def solve_sharded(solve: Callable[..., object], out: str | Path, n: int, *, workers: int = 1,
                  backend: str = "local", ray_address: str | None = None,
                  log: Callable[[str], None] | None = print, **kwargs) -> Path:
    """``solve(out, n, **kwargs)`` split into ``workers`` shards that run in parallel (one
    worker: here, in this process). Raises ``RuntimeError`` naming the shards that failed,
    after the others have finished (their rises are on disk; a re-run resumes)."""
    if not (isinstance(workers, int) and workers >= 1):
        raise ValueError(f"--workers: must be an integer >= 1, got {workers!r}")
    if backend not in BACKENDS:
        raise ValueError(f"--backend: must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if backend == "ray":
        try:
            import ray  # noqa: F401
        except ImportError:
            raise ValueError("--backend ray: ray is not installed (pip install '.[cluster]')"
                             ) from None
    if workers == 1 and backend == "local":
        solve(out, n, log=log, **kwargs)
        return Path(out)
    # workers log to their own stdout, flushed per line (the caller's log need not pickle)
    worker_log = partial(print, flush=True) if log else _quiet
    job = partial(_one_shard, solve, str(out), n, {**kwargs, "log": worker_log}, workers)
    failed = []
    for shard, outcome in run_jobs(job, list(range(workers)), workers=workers, backend=backend,
                                   initializer=worker_init, ray_address=ray_address):
        if isinstance(outcome, BaseException):
            failed.append(f"shard {shard}/{workers}: {type(outcome).__name__}: {outcome}")
        elif log:
            log(f"shard {shard}/{workers} finished")
    if failed:
        raise RuntimeError(f"bank {out}: " + "; ".join(failed))
    return Path(out)
