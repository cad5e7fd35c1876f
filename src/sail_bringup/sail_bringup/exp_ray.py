"""sail-experiment --engine ray: the grid's runs as Ray tasks, on a local Ray or on a Ray cluster.

Each task (one CPU) is one run calling run_one, or a batch of runs calling run_batch
(``--runs-per-process``), in a Ray worker process, so a run trains, resumes and is skipped exactly as in a
local process: the same files, the same summaries, the same results bit for bit. A task whose worker dies
(killed, out of memory, its node lost) is run again by Ray, up to MAX_RETRIES times, and resumes from the
runs' resume files, losing at most one checkpoint interval; a finished run is skipped as always. The tasks
report their progress (run, step, worker pid, node) and learn of the grid's stop through one small actor,
the Channel.

Without an address a local Ray is started on 127.0.0.1 with ``jobs`` CPUs (no dashboard, no usage
reports) and shut down at the end. With one (HOST:PORT of a ``ray start --head``) the cluster's CPUs run
the tasks; every node must have this code and see the output folder at the same absolute path.
"""

from __future__ import annotations

import os
from pathlib import Path
import sys

from sail_bringup.exp_config import ExperimentConfig

MAX_RETRIES = 3  # times a run's task is run again after its worker died
LOCAL_HOST = "127.0.0.1"
_NO_CLUSTER = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
POLL_S = 0.2  # the driver's wait for a finished task between draining the reports


def init_ray(address: str | None, cpus: int) -> bool:
    """Connect to the cluster at ``address``, or start a local Ray of ``cpus`` CPUs on the loopback address.
    True if this call started or connected Ray (the caller shuts it down), False if it was already up.

    The environment is set before Ray is first imported, because Ray reads it then."""
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"  # no usage reports, ever
    if "ray" in sys.modules and sys.modules["ray"].is_initialized():
        return False
    if address is not None:
        import ray

        ray.init(address=address)
        return True
    # Told 127.0.0.1, Ray still replaces it with the address its route to the internet would take, unless
    # the machine is declared no cluster when Ray is imported: then the local Ray (its processes inherit
    # this) lives on the loopback alone. Only for the start: children's `ray start` must not see it.
    before = os.environ.get(_NO_CLUSTER)
    os.environ[_NO_CLUSTER] = "0"
    try:
        import ray

        if ray._private.ray_constants.ENABLE_RAY_CLUSTER:
            raise RuntimeError("Ray was imported before sail_bringup.exp_ray.init_ray: a local Ray would not "
                               "stay on the loopback address")
        ray.init(_node_ip_address=LOCAL_HOST, num_cpus=cpus, include_dashboard=False)
    finally:
        if before is None:
            del os.environ[_NO_CLUSTER]
        else:
            os.environ[_NO_CLUSTER] = before
    return True


class Channel:
    """The actor between the driver and its tasks: the tasks' progress reports, and the grid's stop."""

    def __init__(self):
        self.reports: list[tuple] = []
        self.stopped = False

    def put(self, report: tuple) -> None:
        self.reports.append(report)

    def drain(self) -> list[tuple]:
        reports, self.reports = self.reports, []
        return reports

    def stop(self) -> None:
        self.stopped = True

    def is_stopped(self) -> bool:
        return self.stopped


def run_task(config_dicts: list[dict], out: str, channel) -> list[dict]:
    """One run (run_one), or a batch of runs trained together (run_batch), in a Ray worker, reporting through
    ``channel`` and stopping when it says so."""
    import ray

    from sail_bringup.experiment import guarded_run, run_batch

    configs = [ExperimentConfig.from_dict(d) for d in config_dicts]
    pid, node = os.getpid(), ray.util.get_node_ip_address()

    def should_stop(step):
        return ray.get(channel.is_stopped.remote())

    def batch_progress(i, step, total):
        channel.put.remote((configs[i].run_name, step, pid, node))

    if len(configs) == 1:
        results = [guarded_run(configs[0], out, lambda step, total: batch_progress(0, step, total), should_stop)]
    else:
        results = run_batch(configs, out, batch_progress, should_stop)
    return [{**result, "node": node} for result in results]


def run_on_ray(configs: list[ExperimentConfig], out: str, jobs: int, address: str | None, grid,
               runs_per_process: int = 1):
    """Every run of ``configs`` as a Ray task, up to ``runs_per_process`` runs trained together in each
    (experiment.batches), their reports and results to ``grid`` (experiment.GridProgress); returns the grid's
    StopFlag (set by SIGINT/SIGTERM: the tasks save their resume files and end)."""
    from sail_bringup.experiment import StopFlag, batches

    started = init_ray(address, max(1, jobs))
    import ray

    stop = StopFlag()
    stop.install()
    channel = ray.remote(num_cpus=0)(Channel).remote()
    # SPREAD: runs are CPU-bound and alike, so they go over the nodes rather than fill the head first
    task = ray.remote(num_cpus=1, max_retries=MAX_RETRIES, retry_exceptions=False,
                      scheduling_strategy="SPREAD")(run_task)
    folder = str(Path(out).resolve())  # the tasks' working folder is not the driver's
    pending = {task.remote([c.as_dict() for c in batch], folder, channel): [c.run_name for c in batch]
               for batch in batches(configs, runs_per_process)}
    told = False
    try:
        while pending:
            finished, _ = ray.wait(list(pending), num_returns=1, timeout=POLL_S)
            if stop() and not told:
                channel.stop.remote()
                told = True
            for report in ray.get(channel.drain.remote()):
                grid.report(*report)
            for ref in finished:
                runs = pending.pop(ref)
                try:
                    results = ray.get(ref)
                except ray.exceptions.RayError as exc:  # its worker died MAX_RETRIES + 1 times, or Ray failed
                    results = [{"status": "error", "run": run, "summary": None, "step": 0, "error": repr(exc)}
                               for run in runs]
                for run, result in zip(runs, results, strict=True):
                    grid.result(run, result)
    finally:
        ray.kill(channel)
        if started:
            ray.shutdown()
    return stop
