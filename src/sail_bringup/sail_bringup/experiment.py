"""sail-experiment: the paper's whole procedure headless, on the nodes' cores.

    sail-experiment --m M --seed S --steps N --out DIR [--discretiser random|kmeans] [--evaluate K]
    sail-experiment --grid paper --jobs J [--runs-per-process K] --out DIR [--discretiser random|kmeans|both]
    sail-experiment --grid paper --engine ray [--address HOST:PORT] --out DIR ...

Each run writes into ``DIR/<discretiser>_m<M>_seed<S>/``: ``summed_reward.csv``,
``summary.json``, ``checkpoint.npz`` (the agent's, loadable by agent_node) and ``tracks.npz``.
A run whose summary.json exists is skipped (after checking that it was configured the same);
an interrupted run (Ctrl-C, SIGTERM, or a crash after a periodic checkpoint) resumes from its
``run_state.npz`` and ends exactly as an uninterrupted run would. See exp_trainer for the loop. A grid's
runs are trained up to K to a process, stepped together frame by frame (exp_batch), each writing the files
it writes alone; by default the runs are shared out evenly over the J processes.
A disk that cannot take the run (read-only, full, a file where a folder should be) ends the
command with one ``error:`` line (exit code 2); a run folder it made stays only if it holds
something, and an existing resume file is never replaced by a partial one.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import json
import multiprocessing
import os
from pathlib import Path
import signal
import sys
import time

from sail_agent.core import LEARNERS

from sail_bringup.exp_config import (
    LEARNER_SEEDS,
    PAPER_GRID_M,
    PAPER_GRID_SEEDS,
    ExperimentConfig,
    add_flags,
    config_from_args,
    parse_seeds,
)
from sail_bringup.exp_evaluate import evaluate_run, evaluation_settings
from sail_bringup.exp_files import SUMMARY_NAME, RunStateError, attach_evaluation, remove_stale_files
from sail_bringup.exp_trainer import Trainer

LOG_EVERY_S = 30.0
LAKES_LEARNER = "bc"  # the lakes grid's learner unless --grid-learners says otherwise
LAKES_DEFAULT = "1000-1019"  # the lakes grid's lake seeds unless --grid-lakes says otherwise: the evaluation lakes
LEARNER_EVALUATE_ROUNDS = 25  # evaluation rounds of the learners grid unless --evaluate says otherwise
# Frames an evaluation round of the learners grid may last unless --evaluate-max-steps says otherwise: 4.5x
# the teacher's ~1,300, far beyond the 1.25x a successful learner may take.
LEARNER_EVALUATE_MAX_STEPS = 6_000


class RunMismatch(RuntimeError):
    """A finished run in the output folder was configured differently."""


class DiskError(RuntimeError):
    """The run's folder cannot be made, written or read (read-only, full, not a folder)."""


def disk_error(exc: OSError, folder: Path) -> str:
    """One line for an OSError of a run in ``folder``: the file it concerns and the system's reason."""
    where = exc.filename if exc.filename is not None else folder
    return f"{where}: {exc.strerror or exc}"


def run_folder(out: str | os.PathLike, config: ExperimentConfig) -> Path:
    return Path(out) / config.run_name


def finished_summary(config: ExperimentConfig, folder: Path) -> dict | None:
    """The summary of a finished run with the same training configuration, None if not finished;
    RunMismatch if a finished run there was trained differently."""
    path = folder / SUMMARY_NAME
    if not path.exists():
        return None
    try:
        summary = json.loads(path.read_text())
        finished = ExperimentConfig.from_dict(summary["config"])
    except (ValueError, TypeError, KeyError, AttributeError, OverflowError, RecursionError) as exc:
        raise RunMismatch(f"{path}: not the summary of a finished run ({exc!r}); delete that folder to train "
                          "the run again") from None
    differences = config.training_differences(finished)
    if differences:
        raise RunMismatch(f"{folder}: a finished run configured differently is there: " + "; ".join(differences)
                          + " (use another --out, or delete that folder)")
    return summary


def _evaluation_wanted(config: ExperimentConfig, summary: dict) -> bool:
    k = config.trainer.evaluate_rounds
    if not k:
        return False
    done = summary.get("evaluation")
    if not done:
        return True
    t = config.trainer
    return done.get("settings") != evaluation_settings(t)



def _missing_folders(folder: Path) -> list[Path]:
    """``folder`` and those of its parents that do not exist yet, deepest first."""
    missing = []
    while not folder.exists() and folder != folder.parent:
        missing.append(folder)
        folder = folder.parent
    return missing


def run_one(config: ExperimentConfig, out: str | os.PathLike, progress=None, should_stop=None) -> dict:
    """Train (or resume, or skip) one run, then evaluate it if asked. Returns
    {"status": "skipped" | "trained" | "evaluated" | "interrupted", "run", "summary", "step"}.

    An OSError (a disk that cannot take the run) propagates after the folders this call made are removed
    again when they are empty."""
    folder = run_folder(out, config)
    made = _missing_folders(folder)
    try:
        return _run_one(config, folder, progress, should_stop)
    except OSError:
        for path in made:
            try:
                path.rmdir()
            except OSError:
                break
        raise


def _run_one(config: ExperimentConfig, folder: Path, progress, should_stop) -> dict:
    if folder.is_dir():
        remove_stale_files(folder)
    summary = finished_summary(config, folder)
    status = "skipped"
    if summary is None:
        trainer = Trainer(config, folder)
        try:
            if progress is not None:
                progress(trainer.step, config.agent.total_steps)
            outcome = trainer.train(progress, should_stop)
            if outcome.status == "interrupted":
                return {"status": "interrupted", "run": config.run_name, "summary": None, "step": outcome.step}
            summary = trainer.write_results()
        finally:
            trainer.close()
        status = "trained"
    elif progress is not None:
        progress(config.agent.total_steps, config.agent.total_steps)
    return _evaluated(config, folder, status, summary)


def _evaluated(config: ExperimentConfig, folder: Path, status: str, summary: dict) -> dict:
    """A trained or skipped run's result, after its evaluation if one is wanted."""
    if _evaluation_wanted(config, summary):
        summary = attach_evaluation(folder, evaluate_run(config, folder, config.trainer.evaluate_rounds))
        status = "evaluated" if status == "skipped" else status
    return {"status": status, "run": config.run_name, "summary": summary, "step": summary["steps"]}


def _error(config: ExperimentConfig, message: str) -> dict:
    return {"status": "error", "run": config.run_name, "summary": None, "step": 0, "error": message}


def _batch_trainer(config: ExperimentConfig, out, progress) -> tuple[Trainer | None, dict | None]:
    """A run of a batch: its Trainer if it is to be trained, else its result (skipped, evaluated or error)."""
    folder = run_folder(out, config)
    try:
        if folder.is_dir():
            remove_stale_files(folder)
        summary = finished_summary(config, folder)
        if summary is not None:
            progress(config.agent.total_steps, config.agent.total_steps)
            return None, _evaluated(config, folder, "skipped", summary)
        trainer = Trainer(config, folder)
    except (RunStateError, RunMismatch) as exc:
        return None, _error(config, str(exc))
    except OSError as exc:
        return None, _error(config, disk_error(exc, folder))
    progress(trainer.step, config.agent.total_steps)
    return trainer, None


def run_batch(configs: list[ExperimentConfig], out: str | os.PathLike, progress=None, should_stop=None) -> list[dict]:
    """run_one of each of ``configs`` (runs that may share a batch, exp_batch.batch_key), the runs to train
    trained together in one process (exp_batch.BatchTrainer); ``progress(i, step, total)`` reports configs[i].
    A run's own failure (its resume file, a mismatch, its disk) is its "error" result."""
    from sail_bringup.exp_batch import BatchTrainer

    report = progress or (lambda i, step, total: None)
    results, trainers, index = [None] * len(configs), [], []
    for i, config in enumerate(configs):
        trainer, results[i] = _batch_trainer(config, out, lambda step, total, i=i: report(i, step, total))
        if trainer is not None:
            trainers.append(trainer)
            index.append(i)
    if not trainers:
        return results
    try:
        outcomes = BatchTrainer(trainers).train(lambda r, step, total: report(index[r], step, total), should_stop)
        for i, trainer, outcome in zip(index, trainers, outcomes, strict=True):
            config = configs[i]
            if outcome.status == "interrupted":
                results[i] = {"status": "interrupted", "run": config.run_name, "summary": None, "step": outcome.step}
            else:
                results[i] = _evaluated(config, trainer.folder, "trained", trainer.write_results())
    except OSError as exc:
        for i in index:
            results[i] = results[i] or _error(configs[i], disk_error(exc, run_folder(out, configs[i])))
    finally:
        for trainer in trainers:
            trainer.close()
    return results


def batches(configs: list[ExperimentConfig], runs_per_process: int) -> list[list[ExperimentConfig]]:
    """The grid's runs in batches of at most ``runs_per_process`` runs that may share a process
    (exp_batch.batch_key; a run that may not trains alone). A group of runs is dealt out round robin, so that
    the batches of a grid ordered by m get alike amounts of work."""
    from sail_bringup.exp_batch import batch_key

    groups: dict[str, list[ExperimentConfig]] = {}
    out = []
    for config in configs:
        key = batch_key(config)
        if key is None:
            out.append([config])
        else:
            groups.setdefault(key, []).append(config)
    for group in groups.values():
        n = -(-len(group) // max(1, runs_per_process))
        out += [group[i::n] for i in range(n)]
    return out


def summary_line(result: dict) -> str:
    """One line per finished run."""
    s = result["summary"]
    if s is None:
        return f"{result['run']}: interrupted at step {result['step']:,}; run again to resume"
    reg = s["regression"] or {}
    boats = s["config"]["trainer"]["boats"]
    teachers = s["config"]["trainer"]["teacher_boats"]
    robots = [b for b in boats if b not in teachers]
    contacts = sum(s["per_boat"][b]["boundary_contacts"] for b in robots)
    rounds = sum(s["per_boat"][b]["rounds"] for b in robots)
    rate = s["boat_steps_per_s"]
    line = (f"{result['run']} [{result['status']}]: {s['steps']:,} steps in {s['wall_time_s']:.0f} s "
            f"({rate:,.0f} boat-steps/s), slope {reg.get('slope', float('nan')):.5f}, "
            f"intercept {reg.get('intercept', float('nan')):,.0f}, robots {rounds} rounds / {contacts} contacts")
    ev = s.get("evaluation")
    if ev:
        robots = ev["robots"]
        line += (f"; eval robots clean {robots['success_rate']:.0%} (teacher {ev['teacher']['success_rate']:.0%}) "
                 f"over {ev['rounds']} rounds, frames x{robots.get('steps_ratio_to_teacher') or float('nan'):.2f} "
                 "the teacher's")
        for name, held in (ev.get("held_out") or {}).items():
            line += f", {name} {held['robots']['success_rate']:.0%}"
    return line


# --- progress ---------------------------------------------------------------------------------

class Progress:
    """tqdm bars (one overall, one per active run) on a terminal, or a log line every LOG_EVERY_S otherwise."""

    def __init__(self, mode: str, runs: list[str], totals: dict[str, int], show_overall: bool):
        if mode == "auto":
            mode = "bar" if sys.stderr.isatty() else "log"
        self.mode = mode
        self.totals = totals
        self.done = dict.fromkeys(runs, 0)
        self.started = time.monotonic()
        self.last_log = 0.0
        self.bars: dict[str, object] = {}
        self.free_positions: list[int] = []
        self.overall = None
        if mode == "bar":
            from tqdm import tqdm

            self._tqdm = tqdm
            if show_overall:
                self.overall = tqdm(total=sum(totals.values()), desc="grid", unit="step", unit_scale=True,
                                    position=0, dynamic_ncols=True, smoothing=0.05)

    def start(self, run: str, step: int) -> None:
        """A run's first report: the step it starts from (0, resumed, or all of it when skipped)."""
        if self.overall is not None and step > self.done[run]:
            self.overall.update(step - self.done[run])
        self.done[run] = step
        if self.mode == "bar" and step < self.totals[run]:
            position = self.free_positions.pop(0) if self.free_positions else len(self.bars) + 1
            bar = self._tqdm(total=self.totals[run], initial=step, desc=run, unit="step", unit_scale=True,
                             position=position if self.overall is not None else 0,
                             leave=self.overall is None, dynamic_ncols=True)
            bar.position_index = position
            self.bars[run] = bar

    def update(self, run: str, step: int) -> None:
        delta = step - self.done[run]
        self.done[run] = step
        if self.mode == "bar":
            bar = self.bars.get(run)
            if bar is not None:
                bar.update(delta)
            if self.overall is not None:
                self.overall.update(delta)
        elif self.mode == "log":
            now = time.monotonic()
            if now - self.last_log >= LOG_EVERY_S:
                self.last_log = now
                self.log_line()

    def log_line(self) -> None:
        done, total = sum(self.done.values()), sum(self.totals.values())
        elapsed = time.monotonic() - self.started
        active = ", ".join(f"{r} {s / self.totals[r]:.0%}" for r, s in self.done.items()
                           if 0 < s < self.totals[r])
        print(f"[{elapsed:7.0f} s] {done:,}/{total:,} steps ({done / max(total, 1):.1%}); {active}", flush=True)

    def finish(self, run: str, line: str) -> None:
        bar = self.bars.pop(run, None)
        if bar is not None:
            self.free_positions.append(bar.position_index)
            bar.close()
        self.write(line)

    def write(self, line: str) -> None:
        if self.mode == "bar":
            self._tqdm.write(line)
        elif self.mode == "log" or self.mode == "none":
            print(line, flush=True)

    def close(self) -> None:
        for bar in self.bars.values():
            bar.close()
        if self.overall is not None:
            self.overall.close()


# --- stopping -----------------------------------------------------------------------------------

class StopFlag:
    """Set by SIGINT/SIGTERM (or a multiprocessing Event); runs check it between chunks and save."""

    def __init__(self, event=None):
        self.event = event
        self.raised = False

    def install(self) -> None:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._handler)

    def _handler(self, signum, frame) -> None:
        self.raised = True
        if self.event is not None:
            self.event.set()

    def __call__(self, step: int = 0) -> bool:
        return self.raised or (self.event is not None and self.event.is_set())


_WORKER: dict = {}


def _worker_init(queue, event) -> None:
    _WORKER["queue"] = queue
    _WORKER["stop"] = StopFlag(event)
    _WORKER["stop"].install()


def guarded_run(config: ExperimentConfig, out: str, progress, should_stop) -> dict:
    """run_one in a grid's worker: a run's own failure (its resume file, a mismatch, its disk) becomes an
    "error" result, so that one run cannot stop the grid."""
    try:
        return run_one(config, out, progress, should_stop)
    except (RunStateError, RunMismatch) as exc:
        return {"status": "error", "run": config.run_name, "summary": None, "step": 0, "error": str(exc)}
    except OSError as exc:
        return {"status": "error", "run": config.run_name, "summary": None, "step": 0,
                "error": disk_error(exc, run_folder(out, config))}


def _worker_run(config_dicts: list[dict], out: str) -> list[dict]:
    """One run, or a batch of runs trained together, in a grid's worker process."""
    configs = [ExperimentConfig.from_dict(d) for d in config_dicts]
    queue, pid = _WORKER["queue"], os.getpid()
    if len(configs) == 1:
        def progress(step, total):
            queue.put((configs[0].run_name, step, pid, "local"))

        return [guarded_run(configs[0], out, progress, _WORKER["stop"])]

    def batch_progress(i, step, total):
        queue.put((configs[i].run_name, step, pid, "local"))

    return run_batch(configs, out, batch_progress, _WORKER["stop"])


class GridProgress:
    """The grid's side of its runs, whichever engine runs them: each report (run, step, worker pid, node)
    moves the bars, each result prints the run's line and counts the runs not finished."""

    def __init__(self, progress: Progress, on_report=None):
        self.progress = progress
        self.on_report = on_report  # also called with every report (a test finds a run's worker by it)
        self.workers: dict[str, tuple] = {}
        self.failures = 0

    def report(self, run: str, step: int, pid: int, node: str) -> None:
        if run not in self.workers:  # the first report of a run is where it starts (resumed or 0)
            self.progress.start(run, step)
        else:
            if self.workers[run] != (pid, node):
                self.progress.write(f"{run}: its worker was lost; resuming from step {step:,} in another")
            self.progress.update(run, step)
        self.workers[run] = (pid, node)
        if self.on_report is not None:
            self.on_report(run, step, pid, node)

    def result(self, run: str, result: dict) -> None:
        where = f" (node {result['node']})" if result.get("node") else ""
        if result["status"] == "error":
            self.failures += 1
            self.progress.finish(run, f"{run}: FAILED: {result['error']}{where}")
        else:
            self.failures += result["status"] == "interrupted"
            self.progress.finish(run, summary_line(result) + where)


# --- the command --------------------------------------------------------------------------------

def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sail-experiment", description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--out", required=True, help="output folder; each run gets a subfolder")
    parser.add_argument("--grid", choices=("paper", "learners", "lakes"), default=None,
                        help="the paper's grid (m in {10, 20, 50, 100, 200, 500} x seeds {0, 1}), the "
                             f"learner comparison ({', '.join(LEARNERS)} x seeds {{0, 1, 2}}, "
                             "evaluated with the held-out conditions), or learners x generated lakes "
                             f"(--grid-learners, default {LAKES_LEARNER}, x --grid-lakes, default "
                             f"{LAKES_DEFAULT}, x --grid-seeds, default 0)")
    parser.add_argument("--grid-lakes", default=None,
                        help="lake seeds of the lakes grid: comma-separated seeds and ranges (1000-1019)")
    parser.add_argument("--grid-learners", default=None,
                        help=f"comma-separated variants of the learners grid (of {', '.join(LEARNERS)})")
    parser.add_argument("--grid-m", default=None, help="comma-separated m values of the grid (overrides paper's)")
    parser.add_argument("--grid-seeds", default=None, help="comma-separated seeds of the grid (overrides paper's)")
    parser.add_argument("--jobs", type=int, default=1, help="runs at a time, each in its own process (grid)")
    parser.add_argument("--runs-per-process", type=int, default=None, metavar="K",
                        help="runs trained together in one process, stepped frame by frame as one (exp_batch; "
                             "files as each run alone); default: the grid's runs shared out evenly over --jobs")
    parser.add_argument("--engine", choices=("local", "ray"), default="local",
                        help="run the grid's runs in local processes, or as Ray tasks (see exp_ray)")
    parser.add_argument("--address", default=None, metavar="HOST:PORT",
                        help="with --engine ray: the Ray cluster's head (ray start --head); without it a local "
                             "Ray on 127.0.0.1 with --jobs CPUs")
    parser.add_argument("--progress", choices=("auto", "bar", "log", "none"), default="auto",
                        help="tqdm bars on a terminal, periodic log lines otherwise")
    add_flags(parser)
    return parser


def learner_configs(args: argparse.Namespace) -> list[ExperimentConfig]:
    """The learner comparison: each learner of sail_agent's LEARNERS x seeds, on the flags' other values."""
    names = args.grid_learners.split(",") if args.grid_learners else list(LEARNERS)
    unknown = [n for n in names if n not in LEARNERS]
    if unknown:
        raise ValueError(f"--grid-learners: {unknown} not among {list(LEARNERS)}")
    seeds = [int(v) for v in args.grid_seeds.split(",")] if args.grid_seeds else list(LEARNER_SEEDS)
    configs = []
    for name in names:
        for seed in seeds:
            c = config_from_args(argparse.Namespace(**{**vars(args), "learner": name}), args.m, seed, "random")
            max_steps = args.__dict__.get("trainer.evaluate_max_steps") or LEARNER_EVALUATE_MAX_STEPS
            trainer = replace(c.trainer, label=name, evaluate_held_out=True, evaluate_max_steps=max_steps,
                              evaluate_rounds=c.trainer.evaluate_rounds or LEARNER_EVALUATE_ROUNDS)
            configs.append(replace(c, trainer=trainer))
    return configs


def lake_configs(args: argparse.Namespace) -> list[ExperimentConfig]:
    """Learners x generated lakes x seeds: each run trained and evaluated on its own lake."""
    names = args.grid_learners.split(",") if args.grid_learners else [LAKES_LEARNER]
    unknown = [n for n in names if n not in LEARNERS]
    if unknown:
        raise ValueError(f"--grid-learners: {unknown} not among {list(LEARNERS)}")
    seeds = [int(v) for v in args.grid_seeds.split(",")] if args.grid_seeds else [0]
    configs = []
    for name in names:
        for lake in parse_seeds(args.grid_lakes or LAKES_DEFAULT):
            run_args = argparse.Namespace(**{**vars(args), "learner": name, "lake": lake, "course": None})
            for seed in seeds:
                c = config_from_args(run_args, args.m, seed, "random")
                configs.append(replace(c, trainer=replace(c.trainer, label=f"{name}_lake{lake}")))
    return configs


def grid_configs(args: argparse.Namespace) -> list[ExperimentConfig]:
    if args.grid == "learners":
        return learner_configs(args)
    if args.grid == "lakes":
        return lake_configs(args)
    ms = [int(v) for v in args.grid_m.split(",")] if args.grid_m else list(PAPER_GRID_M)
    seeds = [int(v) for v in args.grid_seeds.split(",")] if args.grid_seeds else list(PAPER_GRID_SEEDS)
    discretisers = ("random", "kmeans") if args.discretiser == "both" else (args.discretiser,)
    # the largest m first: they take longest, so the pool ends with short runs
    return [config_from_args(args, m, seed, d) for m in sorted(ms, reverse=True) for d in discretisers
            for seed in seeds]


def _run_local(configs: list[ExperimentConfig], out: str, jobs: int, grid: GridProgress,
               runs_per_process: int = 1) -> StopFlag:
    """The grid's runs in ``jobs`` local processes at a time, up to ``runs_per_process`` runs in each."""
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    ctx = multiprocessing.get_context("spawn")
    queue, event = ctx.Queue(), ctx.Event()
    stop = StopFlag(event)
    stop.install()
    with ProcessPoolExecutor(max_workers=max(1, jobs), mp_context=ctx, initializer=_worker_init,
                             initargs=(queue, event)) as pool:
        pending = {pool.submit(_worker_run, [c.as_dict() for c in batch], str(out)): [c.run_name for c in batch]
                   for batch in batches(configs, runs_per_process)}
        while pending:
            finished, _ = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            while not queue.empty():
                grid.report(*queue.get())
            for future in finished:
                runs = pending.pop(future)
                try:
                    results = future.result()
                except Exception as exc:  # one failed process must not stop the grid
                    results = [{"status": "error", "run": run, "summary": None, "step": 0, "error": repr(exc)}
                               for run in runs]
                for run, result in zip(runs, results, strict=True):
                    grid.result(run, result)
    return stop


def default_runs_per_process(n_runs: int, jobs: int) -> int:
    """The grid's runs shared out evenly over the jobs: every process trains one batch."""
    return max(1, -(-n_runs // max(1, jobs)))


def run_grid(configs: list[ExperimentConfig], out: str, jobs: int, progress_mode: str, engine: str = "local",
             address: str | None = None, on_report=None, runs_per_process: int | None = None) -> int:
    """Every run of ``configs`` under ``out``: in local processes (engine "local") or as Ray tasks ("ray", on
    the cluster at ``address``, or on a local Ray of ``jobs`` CPUs without one), up to ``runs_per_process``
    runs trained together in each (default ``default_runs_per_process``). Returns the exit code."""
    if runs_per_process is not None and runs_per_process < 1:
        raise ValueError(f"--runs-per-process must be >= 1, got {runs_per_process}")
    totals = {c.run_name: c.agent.total_steps for c in configs}
    progress = Progress(progress_mode, list(totals), totals, show_overall=True)
    for c in configs:
        if (run_folder(out, c) / SUMMARY_NAME).exists():
            progress.start(c.run_name, c.agent.total_steps)
    grid = GridProgress(progress, on_report)
    started = time.monotonic()
    if engine == "ray":
        from sail_bringup.exp_ray import run_on_ray

        # a cluster's CPUs are not known here: one run per task unless told otherwise
        per_task = runs_per_process or (1 if address else default_runs_per_process(len(configs), jobs))
        stop = run_on_ray(configs, out, jobs, address, grid, per_task)
    else:
        stop = _run_local(configs, out, jobs, grid, runs_per_process or default_runs_per_process(len(configs), jobs))
    progress.close()
    print(f"grid: {len(configs)} runs under {out} in {time.monotonic() - started:.0f} s"
          + (f", {grid.failures} not finished" if grid.failures else ""), flush=True)
    return 130 if stop() else (1 if grid.failures else 0)


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.address is not None and args.engine != "ray":
        parser.error("--address needs --engine ray")
    engine = {"engine": args.engine, "address": args.address, "runs_per_process": args.runs_per_process}
    try:
        if args.grid or args.grid_m or args.grid_seeds:
            return run_grid(grid_configs(args), args.out, args.jobs, args.progress, **engine)
        if args.discretiser == "both":
            configs = grid_configs(argparse.Namespace(**{**vars(args), "grid_m": str(args.m),
                                                        "grid_seeds": str(args.seed)}))
            return run_grid(configs, args.out, 1, args.progress, **engine)
        config = config_from_args(args, args.m, args.seed, args.discretiser)
        if args.engine == "ray":
            return run_grid([config], args.out, 1, args.progress, **engine)
        progress = Progress(args.progress, [config.run_name], {config.run_name: args.steps}, show_overall=False)
        stop = StopFlag()
        stop.install()
        first = []

        def report(step, total):
            if not first:
                first.append(step)
                progress.start(config.run_name, step)
            else:
                progress.update(config.run_name, step)

        try:
            result = run_one(config, args.out, report, stop)
        except OSError as exc:
            progress.close()
            raise DiskError(disk_error(exc, run_folder(args.out, config))) from None
        progress.finish(config.run_name, summary_line(result))
        progress.close()
        return 130 if result["status"] == "interrupted" else 0
    except (RunStateError, RunMismatch, DiskError, ValueError) as exc:
        print(f"sail-experiment: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
