"""Hydra launcher that runs multirun jobs on Dask (``hydra/launcher=dask``).

By default a local cluster of worker processes, one thread each, on 127.0.0.1, its comms TLS
with temporary credentials and no dashboard (``hydra.launcher.dashboard=true`` turns it on, on
127.0.0.1); with ``hydra.launcher.address=tls://host:port`` (or tcp://, or
``scheduler_file``) an existing scheduler. Jobs run in parallel, a progress bar counts them,
failed jobs are reported with their overrides, and the results come back in job order. Jobs
that share a cached stage compute it once (the stage cache locks per key), so the workers must
share the cache directory. A scheduler that cannot be reached is one line on stderr and exit
code 1.
"""

import logging
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

from hydra.core.config_store import ConfigStore
from hydra.core.hydra_config import HydraConfig
from hydra.core.singleton import Singleton
from hydra.core.utils import JobReturn, JobStatus, filter_overrides, run_job, setup_globals
from hydra.plugins.launcher import Launcher
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig, open_dict

log = logging.getLogger(__name__)

from pipeline.cluster import THREAD_ENV, ClusterError, dask_client
from pipeline.progress import counter


@dataclass
class DaskLauncherConf:
    _target_: str = "hydra_plugins.dask_launcher.dask_launcher.DaskLauncher"
    #: an existing scheduler (tls://host:port or tcp://host:port); None starts a local cluster
    address: Optional[str] = None
    #: or the JSON file an existing scheduler wrote (``dask scheduler --scheduler-file``)
    scheduler_file: Optional[str] = None
    #: seconds to reach an existing scheduler and complete its handshake
    connect_timeout: float = 10.0
    #: TLS for an existing scheduler (unset: Dask's distributed.comm.tls config)
    tls_ca_file: Optional[str] = None
    tls_client_cert: Optional[str] = None
    tls_client_key: Optional[str] = None
    #: refuse unencrypted comms (unset: true when a TLS file is given)
    require_encryption: Optional[bool] = None
    n_workers: int = 2
    threads_per_worker: int = 1
    #: the local cluster's scheduler and workers listen here
    host: str = "127.0.0.1"
    #: the local cluster's dashboard; off, no HTTP server listens at all
    dashboard: bool = False
    #: where the dashboard listens ("host:port"; ":0" a free port); without a host 127.0.0.1;
    #: unset 127.0.0.1:8787
    dashboard_address: Optional[str] = None
    env: Dict[str, str] = field(default_factory=lambda: dict(THREAD_ENV))
    progress: bool = True


ConfigStore.instance().store(group="hydra/launcher", name="dask", node=DaskLauncherConf,
                             provider="handdesign")


def _execute_job(idx: int, overrides: Sequence[str], hydra_context: HydraContext,
                 config: DictConfig, task_function: TaskFunction, singleton_state: Dict,
                 cwd: str, env: Dict[str, str]) -> JobReturn:
    """Runs on a worker: rebuild Hydra's state, compose the job's config, run it."""
    os.environ.update(env)
    setup_globals()
    Singleton.set_state(singleton_state)
    old = os.getcwd()
    if Path(cwd).is_dir():  # relative paths in the config mean the submitting directory
        os.chdir(cwd)
    try:
        sweep_config = hydra_context.config_loader.load_sweep_config(config, list(overrides))
        with open_dict(sweep_config):
            sweep_config.hydra.job.id = f"{sweep_config.hydra.job.name}_{idx}"
            sweep_config.hydra.job.num = idx
        HydraConfig.instance().set_config(sweep_config)
        ret = run_job(hydra_context=hydra_context, task_function=task_function,
                      config=sweep_config, job_dir_key="hydra.sweep.dir",
                      job_subdir_key="hydra.sweep.subdir")
        # the job's configs hold no live objects; keep what the caller reads
        return ret
    finally:
        os.chdir(old)


class DaskLauncher(Launcher):
    def __init__(self, address: Optional[str] = None, scheduler_file: Optional[str] = None,
                 connect_timeout: float = 10.0, tls_ca_file: Optional[str] = None,
                 tls_client_cert: Optional[str] = None, tls_client_key: Optional[str] = None,
                 require_encryption: Optional[bool] = None, n_workers: int = 2,
                 threads_per_worker: int = 1, host: str = "127.0.0.1",
                 dashboard: bool = False, dashboard_address: Optional[str] = None,
                 env: Optional[Dict] = None, progress: bool = True) -> None:
        self.address = address
        self.scheduler_file = scheduler_file
        self.connect_timeout = float(connect_timeout)
        self.tls = {"tls_ca_file": tls_ca_file, "tls_client_cert": tls_client_cert,
                    "tls_client_key": tls_client_key, "require_encryption": require_encryption}
        self.n_workers = n_workers
        self.threads_per_worker = threads_per_worker
        self.host = host
        self.dashboard = bool(dashboard)
        self.dashboard_address = dashboard_address
        self.env = dict(env or THREAD_ENV)
        self.progress = progress
        self.config: Optional[DictConfig] = None
        self.task_function: Optional[TaskFunction] = None
        self.hydra_context: Optional[HydraContext] = None

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction,
              config: DictConfig) -> None:
        self.config = config
        self.task_function = task_function
        self.hydra_context = hydra_context

    def launch(self, job_overrides: Sequence[Sequence[str]],
               initial_job_idx: int) -> Sequence[JobReturn]:
        assert self.config is not None and self.hydra_context is not None
        assert self.task_function is not None
        setup_globals()
        sweep_dir = Path(str(self.config.hydra.sweep.dir))
        sweep_dir.mkdir(parents=True, exist_ok=True)
        where = (self.address or self.scheduler_file
                 or f"local cluster ({self.n_workers} workers on {self.host}, TLS)")
        log.info(f"Launching {len(job_overrides)} jobs on Dask: {where}")
        if self.dashboard_address is not None and not self.dashboard:
            # dashboard_address alone used to turn the dashboard on
            log.warning("hydra.launcher.dashboard_address is ignored without "
                        "hydra.launcher.dashboard=true")
        state = Singleton.get_state()
        try:
            with dask_client(self.address, self.n_workers, self.threads_per_worker, self.host,
                             self.dashboard_address, self.env, dashboard=self.dashboard,
                             scheduler_file=self.scheduler_file,
                             connect_timeout=self.connect_timeout, **self.tls) as client:
                results, errors = self._run(client, job_overrides, initial_job_idx, state)
        except ClusterError as exc:
            # Hydra would print an exception with its traceback; SystemExit passes through
            # its error reporting, so the user sees this line and the exit code only
            print(f"error: {exc}", file=sys.stderr, flush=True)
            raise SystemExit(1) from None
        for i, msg in sorted(errors.items()):
            lst = " ".join(filter_overrides(job_overrides[i]))
            first = msg.splitlines()[0] if msg else ""
            log.error(f"job #{initial_job_idx + i} failed ({lst}): {first}")
        return results

    def _run(self, client: Any, job_overrides: Sequence[Sequence[str]], initial_job_idx: int,
             state: Dict) -> Any:
        from distributed import as_completed

        futures = {}
        for i, overrides in enumerate(job_overrides):
            idx = initial_job_idx + i
            log.info(f"\t#{idx} : {' '.join(filter_overrides(overrides))}")
            fut = client.submit(_execute_job, idx, list(overrides), self.hydra_context,
                                self.config, self.task_function, state, os.getcwd(),
                                self.env, pure=False, key=f"hydra-job-{idx}-{os.getpid()}")
            futures[fut] = i
        results: List[Optional[JobReturn]] = [None] * len(job_overrides)
        errors: Dict[int, str] = {}
        with counter("jobs", len(futures), self.progress, log.info) as advance:
            for fut in as_completed(list(futures), loop=client.loop):
                i = futures[fut]
                try:
                    ret = fut.result()
                except Exception as exc:  # the worker itself failed, not the job
                    ret = JobReturn()
                    ret.overrides = list(job_overrides[i])
                    ret.status = JobStatus.FAILED
                    ret.return_value = exc
                results[i] = ret
                if ret.status == JobStatus.FAILED:
                    errors[i] = str(ret._return_value)
                advance(f"#{initial_job_idx + i} {ret.status.name.lower()}")
        return [r for r in results if r is not None], errors
