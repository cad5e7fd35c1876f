"""The files of a run folder under crafted input and failing disks: the resume file holds data only and every
field of it is checked; a disk that cannot take the run ends sail-experiment with one error line."""

from __future__ import annotations

from dataclasses import replace
import hashlib
import io
import json
import os
from pathlib import Path
import pickle
import shutil
import subprocess
import sys

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from sail_agent.core import AgentConfig
from sail_agent.core.checkpoint import _digest, encode_checkpoint, read_checkpoint
from sail_bringup.exp_config import ExperimentConfig, TrainerConfig
from sail_bringup.exp_files import CHECKPOINT_NAME, RUN_STATE_NAME, SUMMARY_NAME, RunStateError
from sail_bringup.exp_resume import RUN_STATE_FORMAT, RUN_STATE_VERSION
from sail_bringup.exp_trainer import Trainer
from sail_bringup.experiment import main, run_one

HERE = Path(__file__).resolve().parent
STOP_AT = 2_000  # the first resume file: past the teacher's first round, so the paper learner has its partition
TRACK_ROWS = 200  # the last 800 of 3,000 frames, every 4th
DQFD = {"learner": "dqfd", "pretrain_updates": 20, "hidden_units": 8, "batch_size": 4, "replay_capacity": 500}
FLAGS = ["--m", "10", "--steps", "3000", "--teach-rounds", "2", "--anchor-steps", "5000", "--progress", "none"]


def small_config(learner: str = "paper") -> ExperimentConfig:
    agent = AgentConfig(m=10, seed=0, total_steps=3_000, teach_rounds=2, anchor_steps=5_000,
                        **(DQFD if learner == "dqfd" else {}))
    trainer = TrainerConfig(checkpoint_every_steps=STOP_AT, track_last_steps=4 * TRACK_ROWS, track_every_steps=4)
    return ExperimentConfig(agent=agent, trainer=trainer)


def interrupt(config: ExperimentConfig, out: Path) -> Path:
    """The folder of ``config``'s run stopped at its first resume file."""
    assert run_one(config, out, should_stop=lambda step: True)["status"] == "interrupted"
    return out / config.run_name


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    config = small_config()
    return config, interrupt(config, tmp_path_factory.mktemp("paper"))


@pytest.fixture(scope="module")
def dqfd_run(tmp_path_factory):
    config = small_config("dqfd")
    return config, interrupt(config, tmp_path_factory.mktemp("dqfd"))


def contents(folder: Path) -> tuple[dict, dict[str, np.ndarray]]:
    return read_checkpoint(folder / RUN_STATE_NAME, "good", RUN_STATE_FORMAT, RUN_STATE_VERSION)


def write_state(folder: Path, header: dict, arrays: dict[str, np.ndarray]) -> Path:
    """A resume file of ``header`` and ``arrays`` with a valid SHA-256, in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / RUN_STATE_NAME
    path.write_bytes(encode_checkpoint(header, arrays, RUN_STATE_FORMAT, RUN_STATE_VERSION))
    return path


class Touch:
    """Unpickling this creates ``path``: the marker of code run from a file."""

    def __init__(self, path: Path):
        self.path = path

    def __reduce__(self):
        return Path.touch, (self.path,)


def test_a_pickle_in_the_resume_file_is_never_run(tmp_path, paper_run):
    config, _ = paper_run
    folder = tmp_path / config.run_name
    folder.mkdir()
    marker = tmp_path / "code_ran"
    payload = pickle.dumps({"format": "sail_bringup.run_state", "version": 1, "touch": Touch(marker)})
    digest = hashlib.sha256(payload).hexdigest().encode()
    (folder / RUN_STATE_NAME).write_bytes(b"SAILRUNSTATE\n" + digest + b"\n" + payload)  # the old format, well made
    with pytest.raises(RunStateError, match="not a readable sail_bringup.run_state file"):
        Trainer(config, folder)
    assert not marker.exists()
    header, arrays = contents(paper_run[1])
    write_state(folder, header, {**arrays, "rewards": np.array([Touch(marker)], dtype=object)})
    with pytest.raises(RunStateError, match="entry 'rewards.npy' has dtype object, not a plain number type"):
        Trainer(config, folder)
    assert not marker.exists()


def _mutated(arrays: dict, name: str, change) -> dict:
    """``arrays`` with a copy of ``name`` changed in place by ``change`` (or replaced by what it returns)."""
    a = arrays[name].copy()
    replaced = change(a)
    return {**arrays, name: a if replaced is None else replaced}


def _set(index, value):
    def change(a):
        a[index] = value
    return change


FIELD_CASES = [
    ("world_istate", _set((0, 0), 7), {}, "field 'world_istate' column 0 holds 7, expected below 2"),
    ("world_istate", _set((1, 1), 2), {}, "field 'world_istate' column 1 holds 2, expected below 2"),
    ("world_state", _set((0, 3), np.nan), {}, "field 'world_state' is not finite everywhere"),
    ("world_state", _set((2, 0), 1e9), {}, "field 'world_state' column 0 leaves [-315.407, 315.407]"),
    ("world_wind", _set(0, 1e200), {}, "faster than 1000.0 m/s"),
    ("agent.prev_cell", _set(1, 10 ** 9), {}, "the agent's checkpoint in it is unusable: {path} (its agent "
                                             "checkpoint): field 'prev_cell' holds 1000000000, expected below 10"),
    ("rewards", _set(0, np.inf), {}, "field 'rewards' is not finite everywhere"),
    ("counts", _set((0, 0), -1), {}, "field 'counts' holds -1, below 0"),
    ("round_log", lambda a: np.array([[5, 9, 0]]), {},
     f"field 'round_log' has a row that is not (frame in [1, {STOP_AT}], boat in [0, 3), contacts)"),
    ("track", lambda a: a[:-1], {}, f"field 'track' has shape ({TRACK_ROWS - 1}, 3, 3), expected ({TRACK_ROWS}, 3, 3)"),
    (None, None, {"step": STOP_AT - 1}, f"agent at step {STOP_AT}, run state at {STOP_AT - 1}"),
    (None, None, {"autopilot": {"target_index": 0, "side": 5, "desired_heading_rad": None, "last_xy": None}},
     "field 'autopilot.side' is 5, expected an integer in [0, 1]"),
    (None, None, {"loop": {"frame": 7, "anchoring_known": True, "teaching": {"takeover": None, "taught": [False] * 3}}},
     f"field 'loop.frame' is 7, expected an integer in [{STOP_AT}, {STOP_AT}]"),
    (None, None, {"world": {"frame": STOP_AT, "rng": {"bit_generator": "PCG64"}, "wind_shift_rad": 0.0,
                            "wind_gust_fraction": 0.0, "restart_rng": {"bit_generator": "PCG64"}}},
     "field 'world.rng' is not a PCG64 generator state"),
    (None, None, {"config": {"agent": 5}}, "field 'config' is not a run's configuration"),
]


@pytest.mark.parametrize("name, change, header_changes, message", FIELD_CASES)
def test_crafted_fields_of_the_resume_file_are_refused_naming_the_field(tmp_path, paper_run, name, change,
                                                                          header_changes, message):
    config, good = paper_run
    header, arrays = contents(good)
    if name is not None:
        arrays = _mutated(arrays, name, change)
    folder = tmp_path / config.run_name
    path = write_state(folder, {**header, **header_changes}, arrays)
    with pytest.raises(RunStateError) as info:
        Trainer(config, folder)
    text = str(info.value)
    assert text.startswith(f"{path}: ") and message.format(path=path) in text
    assert text.endswith("; delete it to start the run afresh")


def test_a_number_json_does_not_allow_in_the_header_is_refused(tmp_path, paper_run):
    config, good = paper_run
    header, arrays = contents(good)
    folder = tmp_path / config.run_name
    header_bytes = json.dumps({**header, "wall_time_s": float("nan")}, sort_keys=True).encode()
    buffer = io.BytesIO()  # the container as encode_checkpoint makes it, with a SHA-256 that holds
    np.savez(buffer, header=np.frombuffer(header_bytes, dtype=np.uint8),
             sha256=np.frombuffer(_digest(header_bytes, arrays).encode(), dtype=np.uint8), **arrays)
    folder.mkdir()
    path = folder / RUN_STATE_NAME
    path.write_bytes(buffer.getvalue())
    with pytest.raises(RunStateError, match=f"^{path}: header is not valid JSON: NaN is not a number JSON allows"):
        Trainer(config, folder)


def test_extra_and_missing_fields_are_refused(tmp_path, paper_run):
    config, good = paper_run
    header, arrays = contents(good)
    folder = tmp_path / config.run_name
    path = write_state(folder, header, {**arrays, "surprise": np.zeros(2)})
    with pytest.raises(RunStateError, match=f"^{path}: fields \\['surprise'\\] are no fields of this checkpoint"):
        Trainer(config, folder)
    del arrays["world_wind"]
    write_state(folder, header, arrays)
    with pytest.raises(RunStateError, match="field 'world_wind' is missing"):
        Trainer(config, folder)


def test_a_resumed_dqfd_run_equals_the_uninterrupted_one(tmp_path, dqfd_run):
    config, stopped = dqfd_run
    resumed = tmp_path / "resumed" / config.run_name
    shutil.copytree(stopped, resumed)
    assert run_one(config, resumed.parent)["status"] == "trained"
    assert run_one(config, tmp_path / "plain")["status"] == "trained"
    plain = tmp_path / "plain" / config.run_name
    (a_header, a_arrays), (b_header, b_arrays) = (read_checkpoint(f / CHECKPOINT_NAME) for f in (resumed, plain))
    assert a_header == b_header and sorted(a_arrays) == sorted(b_arrays)
    for name in a_arrays:
        np.testing.assert_array_equal(a_arrays[name], b_arrays[name], err_msg=name)
    assert (resumed / "summed_reward.csv").read_bytes() == (plain / "summed_reward.csv").read_bytes()
    with np.load(resumed / "tracks.npz") as a, np.load(plain / "tracks.npz") as b:
        np.testing.assert_array_equal(a["training"], b["training"])


# --- property: crafted resume files either resume and run, or are refused with RunStateError ----------------

ODD_VALUES = (None, -5, -1, 0, 1, 3, 10 ** 9, 2 ** 62, 10 ** 30, -1.5, 0.5, 1e308, "x", [], {}, True, [1, 2])
ODD_NUMBERS = (-5, -1, 0, 3, 10 ** 9, 2 ** 62 - 1, -(2 ** 63), np.nan, np.inf, -np.inf, 1e308, 1e-300)
DTYPES = (np.int64, np.int32, np.float64, np.float32, np.bool_, np.uint8)


@st.composite
def mutations(draw, header: dict, arrays: dict):
    """(header, arrays) with one field, or one entry of a header mapping, dropped, added, retyped, reshaped or
    given an odd value."""
    header, arrays = dict(header), dict(arrays)
    if draw(st.booleans()):
        key = draw(st.sampled_from(sorted(header)))
        value = header[key]
        if isinstance(value, dict) and value and draw(st.booleans()):
            value = dict(value)
            inner = draw(st.sampled_from(sorted(value)))
            if draw(st.booleans()):
                del value[inner]
            else:
                value[inner] = draw(st.sampled_from(ODD_VALUES))
            header[key] = value
        elif draw(st.booleans()):
            del header[key]
        else:
            header[key] = draw(st.sampled_from(ODD_VALUES))
        return header, arrays
    name = draw(st.sampled_from(sorted(arrays)))
    a = arrays[name].copy()
    op = draw(st.sampled_from(("drop", "number", "dtype", "shape", "extra")))
    with np.errstate(invalid="ignore", over="ignore"):
        if op == "drop":
            del arrays[name]
        elif op == "number" and a.size:
            value = draw(st.sampled_from(ODD_NUMBERS))
            if not np.issubdtype(a.dtype, np.floating):
                value = np.array(value).astype(a.dtype) if np.isfinite(value) else 0
            a.flat[draw(st.integers(0, a.size - 1))] = value
            arrays[name] = a
        elif op == "dtype":
            arrays[name] = a.astype(draw(st.sampled_from(DTYPES)))
        elif op == "shape":
            arrays[name] = draw(st.sampled_from((a[:-1], np.concatenate([a, a[:1]]), a[None], a.reshape(-1))))
        else:
            arrays["unexpected"] = a
    return header, arrays


def _check_mutations(config: ExperimentConfig, good: Path, work: Path, max_examples: int) -> None:
    header, arrays = contents(good)

    @settings(max_examples=max_examples, deadline=None, database=None, derandomize=True,
              suppress_health_check=list(HealthCheck))
    @given(mutations(header, arrays))
    def check(mutated):
        write_state(work, *mutated)
        try:
            trainer = Trainer(config, work)
        except RunStateError:
            return
        trainer.loop.run(3)

    check()


def crafted_resume_files_property(paper_folder: str, dqfd_folder: str, work: str, max_examples: int = 200) -> None:
    """For both learners' interrupted runs: a resume file with one crafted field (and a valid SHA-256) resumes
    and runs a few frames, or is refused with RunStateError; anything else fails (run in a child process)."""
    for learner, folder in (("paper", paper_folder), ("dqfd", dqfd_folder)):
        config = small_config(learner)
        _check_mutations(config, Path(folder), Path(work) / learner / config.run_name, max_examples)


def test_crafted_resume_files_with_valid_checksums_resume_or_are_refused(tmp_path, paper_run, dqfd_run):
    code = (f"import sys; sys.path.insert(0, {str(HERE)!r}); import {Path(__file__).stem} as t; "
            f"t.crafted_resume_files_property({str(paper_run[1])!r}, {str(dqfd_run[1])!r}, {str(tmp_path)!r}); "
            "print('all examples held')")
    done = subprocess.run([sys.executable, "-X", "faulthandler", "-c", code], capture_output=True, text=True,
                          timeout=600, cwd=HERE, env=dict(os.environ))
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-5000:]
    assert done.stdout.strip().splitlines()[-1] == "all examples held"


# --- disks that cannot take the run -------------------------------------------------------------------------


@pytest.fixture
def tmpfs(tmp_path):
    """A tmpfs mounted at a fresh folder, ``mount(options)`` to (re)mount it; unmounted at teardown."""
    point = tmp_path / "disk"
    point.mkdir()
    mounted = []

    def mount(options: str, remount: bool = False) -> Path:
        args = ["mount", "-o", f"remount,{options}", str(point)] if remount else \
            ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(point)]
        done = subprocess.run(args, capture_output=True, text=True)
        if done.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
        mounted.append(point)
        return point

    yield mount
    if mounted:
        subprocess.run(["umount", "-l", str(point)], check=True)


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("sail-experiment: error: ")
    return lines[0]


def test_a_read_only_out_folder_gives_one_error_line_and_no_run_folder(tmpfs, capsys):
    disk = tmpfs("size=1m")
    tmpfs("ro", remount=True)
    assert main([*FLAGS, "--out", str(disk / "runs")]) == 2
    assert _one_error_line(capsys) == f"sail-experiment: error: {disk / 'runs'}: Read-only file system"
    assert os.listdir(disk) == []


def test_a_full_disk_gives_one_error_line_and_leaves_no_empty_run_folder(tmpfs, capsys):
    disk = tmpfs("size=4k")
    assert main([*FLAGS, "--out", str(disk / "runs")]) == 2
    assert _one_error_line(capsys) == f"sail-experiment: error: {disk / 'runs' / 'random_m010_seed0'}: " \
                                      "No space left on device"
    assert os.listdir(disk) == []


def test_a_full_disk_keeps_the_existing_resume_file_intact(tmpfs, capsys, tmp_path):
    stopped = interrupt(replace(small_config(), trainer=replace(small_config().trainer, checkpoint_every_steps=1_000,
                                                                track_last_steps=20_000)), tmp_path / "first")
    state = (stopped / RUN_STATE_NAME).read_bytes()
    disk = tmpfs(f"size={len(state) + (64 << 10)}")
    folder = disk / stopped.name
    shutil.copytree(stopped, folder)
    fd = os.open(disk / "filler", os.O_WRONLY | os.O_CREAT)  # the rest of the disk
    try:
        while os.write(fd, b"\0" * 4096):
            pass
    except OSError:
        pass
    finally:
        os.close(fd)
    flags = [*FLAGS, "--checkpoint-every-steps", "1000", "--track-last-steps", "20000", "--out", str(disk)]
    assert main(flags) == 2
    assert _one_error_line(capsys).endswith(": No space left on device")
    assert (folder / RUN_STATE_NAME).read_bytes() == state
    assert sorted(os.listdir(folder)) == [RUN_STATE_NAME]


def test_a_file_where_the_out_folder_should_be_gives_one_error_line(tmp_path, capsys):
    out = tmp_path / "not_a_folder"
    out.write_text("a file")
    assert main([*FLAGS, "--out", str(out)]) == 2
    line = _one_error_line(capsys)
    assert line == f"sail-experiment: error: {out / 'random_m010_seed0'}: Not a directory"
    assert out.read_text() == "a file"


def test_a_crafted_summary_is_refused_with_one_error_line(tmp_path, capsys):
    folder = tmp_path / "random_m010_seed0"
    folder.mkdir()
    (folder / SUMMARY_NAME).write_text('{"config": {"agent": 5}}')
    assert main([*FLAGS, "--out", str(tmp_path)]) == 2
    assert _one_error_line(capsys).startswith(f"sail-experiment: error: {folder / SUMMARY_NAME}: not the summary "
                                              "of a finished run")


def test_stale_temporary_files_of_a_killed_run_are_removed_at_start(tmp_path, paper_run):
    config, stopped = paper_run
    out = tmp_path / "out"
    folder = out / config.run_name
    shutil.copytree(stopped, folder)
    stale = [f".{RUN_STATE_NAME}.a1b2c3d4.tmp", f".{CHECKPOINT_NAME}.Zz_09xyW.tmp", ".summary.json.abcdefgh.tmp",
             ".curve_checkpoint.npz"]
    kept = ["notes.txt", f".{RUN_STATE_NAME}.tmp"]
    for name in stale + kept:
        (folder / name).write_bytes(b"left by a killed writer")
    assert run_one(config, out, should_stop=lambda step: True)["status"] == "interrupted"
    assert sorted(os.listdir(folder)) == sorted([RUN_STATE_NAME, *kept])
