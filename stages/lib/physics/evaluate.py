"""Many simulated runs at once on Dask: a batch of (controller settings, perturbation) pairs,
each one ``run_trial`` task, or any batch of jobs (``map``: a refinement's re-fitted plans).

Where they run: in a process with a Dask client already (a script under
``distributed.Client``) on that client; inside a Dask worker (a sweep's job, the
regression) in the job's own process, one after the other: the cluster's other slots are
busy with the sweep's other jobs, and a job that left its slot while it waited for its
trials (``worker_client``) would let another job into its process, whose log and run
records would then mix with its own; else on the cluster the ``dask`` config node names: an
existing scheduler's address, or a local cluster of ``workers`` processes that lives as long
as the stage. A small batch (a simulation's few perturbed runs) without a client runs on
``workers`` processes forked from this one, which start in milliseconds with everything
this process has loaded (a new cluster would take longer to start than the runs), or in
this process where the system cannot fork or one worker is asked for. Every trial is a pure
function of its inputs, so where it ran never changes a result, and a worker lost mid-batch
only costs time: the scheduler runs its tasks again elsewhere
(``distributed.scheduler.allowed-failures``).
"""
from __future__ import annotations

from contextlib import contextmanager
from typing import Any, Callable, Iterator, Mapping, Sequence

from stages.lib.physics.perturb import Perturbation
from stages.lib.physics.trial import Setup, run_trial


def trial_with(setup: Setup, params: Mapping[str, Any], p: Perturbation) -> dict[str, Any]:
    """One run of setup under the controller settings params and perturbation p."""
    return run_trial(setup.with_params(params), p)


class Batch:
    """Runs of one setup on a Dask client: ``batch(settings, perturbations)`` is one outcome
    per (settings, perturbation) pair, in their order; ``where`` says where they run."""

    def __init__(self, client: Any, setup: Setup, where: str) -> None:
        self.client, self.setup, self.where = client, setup, where

    def __call__(self, params: Sequence[Mapping[str, Any]], ps: Sequence[Perturbation]
                 ) -> list[dict]:
        return self.map(trial_with, [(self.setup, dict(s), p) for s, p in zip(params, ps)])

    def map(self, fn: Callable[..., Any], jobs: Sequence[tuple]) -> list[Any]:
        """fn(*job) for every job, in their order (fn importable, jobs picklable)."""
        # the setup travels with every task (tens of kB), not as scattered data that a lost
        # worker could take with it
        futures = [self.client.submit(fn, *job, pure=False) for job in jobs]
        return self.client.gather(futures)


class InProcess:
    """The same batch, run one after the other in this process."""

    where = "in this process, one after the other"

    def __init__(self, setup: Setup) -> None:
        self.setup = setup

    def __call__(self, params: Sequence[Mapping[str, Any]], ps: Sequence[Perturbation]
                 ) -> list[dict]:
        return self.map(trial_with, [(self.setup, s, p) for s, p in zip(params, ps)])

    def map(self, fn: Callable[..., Any], jobs: Sequence[tuple]) -> list[Any]:
        return [fn(*job) for job in jobs]


class Forked:
    """The same batch on ``workers`` processes forked from this one, each given every
    ``workers``-th trial, the results gathered in the batch's order."""

    def __init__(self, setup: Setup, workers: int) -> None:
        self.setup, self.workers = setup, workers
        self.where = f"on {workers} processes forked from this one"

    def __call__(self, params: Sequence[Mapping[str, Any]], ps: Sequence[Perturbation]
                 ) -> list[dict]:
        return self.map(trial_with, [(self.setup, dict(s), p) for s, p in zip(params, ps)])

    def map(self, fn: Callable[..., Any], jobs: Sequence[tuple]) -> list[Any]:
        import multiprocessing

        if len(jobs) < 2:
            return [fn(*job) for job in jobs]
        with multiprocessing.get_context("fork").Pool(min(self.workers, len(jobs))) as pool:
            return pool.starmap(fn, jobs, chunksize=1)


def can_fork() -> bool:
    """Whether this system starts processes by forking (POSIX, not macOS's default)."""
    import multiprocessing
    import sys

    return sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods()


@contextmanager
def trials(setup: Setup, dask: Mapping[str, Any] | None = None, small: bool = False
           ) -> Iterator[Batch | InProcess]:
    """Runs of ``setup`` on Dask for as long as the context lives (see the module);
    ``small``: on a client already there, else on processes forked from this one (see the
    module)."""
    from pipeline.cluster import current, dask_client

    kind, found = current()
    if kind == "worker":
        # a sweep's or the regression's job (see the module)
        yield InProcess(setup)
        return
    if kind == "client":
        yield Batch(found, setup, "on this process's Dask client")
        return

    dask = dict(dask or {})
    address, workers = dask.get("address"), int(dask.get("workers", 2))
    if small and not address:
        yield Forked(setup, workers) if workers > 1 and can_fork() else InProcess(setup)
        return
    with dask_client(address, workers) as client:
        yield Batch(client, setup, f"on the scheduler at {address}" if address
                    else f"on a local cluster of {workers} worker processes")
