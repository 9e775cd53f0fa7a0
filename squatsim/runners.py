"""Run the jobs of a template run in parallel, on local cores (spawned processes) or as Ray
tasks; each runner yields ``(unit, summary)``, or ``(unit, exception)`` for a failed job, as
jobs finish, and advances the progress bar by training steps."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from multiprocessing import get_context

from squatsim.jobs import run_unit
from squatsim.presets import OptionError
from squatsim.solver import SolverConfig
from squatsim.units import Unit


def worker_init() -> None:
    """Set up a worker process: one torch thread, and no life beyond the parent's."""
    import torch

    torch.set_num_threads(1)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    die_with_parent()


def die_with_parent() -> None:
    """On Linux, end this worker when the parent run dies (no orphaned trainings)."""
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        try:
            ctypes.CDLL("libc.so.6").prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
        except OSError:
            pass


def job_steps(unit: Unit, solver: SolverConfig) -> int:
    """Training steps of one job (none for a selection job)."""
    return 0 if unit.stage == 2 else solver.total_steps


def run_local(root: str, units: list[Unit], solver: SolverConfig, workers: int, bar
              ) -> Iterator[tuple[Unit, dict | BaseException]]:
    """Run ``units`` in up to ``workers`` spawned processes; the bar follows running trainings."""
    ctx = get_context("spawn")
    with ctx.Manager() as manager:
        progress = manager.dict()
        pool = ProcessPoolExecutor(max_workers=min(workers, len(units)), mp_context=ctx,
                                   initializer=worker_init)
        try:
            futures = {pool.submit(run_unit, root, u, solver, progress): u for u in units}
            done_steps = 0
            pending = set(futures)
            while pending:
                finished, pending = wait(pending, timeout=1.0, return_when=FIRST_COMPLETED)
                for f in finished:
                    done_steps += job_steps(futures[f], solver)
                    progress.pop((futures[f].omega, futures[f].trial), None)
                    try:
                        yield futures[f], f.result()
                    except Exception as err:  # a crashed or killed worker
                        yield futures[f], err
                running = sum(progress.values())
                bar.n = min(bar.total, done_steps + running)
                bar.refresh()
        except KeyboardInterrupt:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=True)


def run_ray(root: str, units: list[Unit], solver: SolverConfig, workers: int, bar
            ) -> Iterator[tuple[Unit, dict | BaseException]]:
    """Run ``units`` as Ray tasks: on the cluster ``RAY_ADDRESS`` names, else a local instance
    of ``workers`` CPUs."""
    try:
        import ray
    except ImportError as err:
        raise OptionError("--backend ray: ray is not installed (pip install '.[cluster]')") from err
    if not ray.is_initialized():
        # RAY_ADDRESS (the usual setting) selects a cluster; without it a local instance starts
        ray.init(num_cpus=None if os.environ.get("RAY_ADDRESS") else workers,
                 ignore_reinit_error=True, log_to_driver=False)

    @ray.remote(num_cpus=1)
    def remote_unit(unit: Unit) -> dict:
        worker_init()
        return run_unit(root, unit, solver)

    refs = {remote_unit.remote(u): u for u in units}
    pending = list(refs)
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        for ref in ready:
            try:
                yield refs[ref], ray.get(ref)
            except Exception as err:
                yield refs[ref], err
            bar.update(job_steps(refs[ref], solver))
