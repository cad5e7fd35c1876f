"""Crafted checkpoints with valid SHA-256s: every field is checked before use, for both learners.

A checkpoint that loads must then step; every other one is refused with CheckpointError naming the field.
Loads that could end in a signal (an out-of-bounds write in a compiled kernel) run in a child process.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
import subprocess
import sys
import zipfile

from agent_toy import RingWorld, in_paper_world, run
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from sail_agent.core import (
    AgentConfig,
    CheckpointCorrupt,
    CheckpointError,
    CheckpointInvalid,
    Checkpoints,
    SharedAgent,
)
from sail_agent.core.checkpoint import encode_checkpoint, read_checkpoint
from sail_agent.core.network_step import DEMO_CAPACITY

HERE = Path(__file__).resolve().parent
BOATS = ["teacher", "robot1", "robot2"]
DQFD = {"learner": "dqfd", "pretrain_updates": 5, "hidden_units": 8, "batch_size": 4, "replay_capacity": 50,
        "train_every_steps": 2}


def trained(learner: str) -> tuple[SharedAgent, RingWorld]:
    """An agent of ``learner`` 300 frames in (past recording, replays wrapped for dqfd) and its toy world."""
    config = in_paper_world(AgentConfig(m=20, teach_rounds=2, anchor_steps=150, total_steps=900,
                                        measure_every_steps=50, seed=3, **(DQFD if learner == "dqfd" else {})))
    agent = SharedAgent(config, BOATS, ["teacher"], 72)
    world = RingWorld(3)
    run(agent, world, 300)
    return agent, world


def load_and_step(data: bytes, world: RingWorld, frames: int = 3) -> str:
    """'stepped' when the checkpoint loads and steps ``frames`` frames; CheckpointError propagates."""
    agent = SharedAgent.load(data, label="crafted")
    for _ in range(frames):
        agent.step(world.states(), world.reward, world.applied)
    return "stepped"


def crafted(agent: SharedAgent, header_changes=None, array_changes=None, drop=()) -> bytes:
    """``agent``'s checkpoint with fields changed or dropped, its SHA-256 recomputed (valid)."""
    header, arrays = read_checkpoint(agent.checkpoint_bytes(), "good")
    header.update(header_changes or {})
    arrays.update(array_changes or {})
    for name in drop:
        (header if name in header else arrays).pop(name)
    return encode_checkpoint(header, arrays)


@pytest.fixture(scope="module")
def paper():
    return trained("paper")


@pytest.fixture(scope="module")
def dqfd():
    return trained("dqfd")


CHILD = """
import sys
sys.path.insert(0, sys.argv[2])
from test_agent_checkpoint_fields import load_and_step, RingWorld
from sail_agent.core import CheckpointError
try:
    print(load_and_step(open(sys.argv[1], "rb").read(), RingWorld(3)))
except CheckpointError as exc:
    print(exc)
"""


def in_child(tmp_path: Path, data: bytes) -> tuple[int, str]:
    """(exit code, last line) of loading ``data`` and stepping, in a child process: a signal there fails the
    test instead of ending pytest."""
    path = tmp_path / "crafted.npz"
    path.write_bytes(data)
    done = subprocess.run([sys.executable, "-X", "faulthandler", "-c", CHILD, str(path), str(HERE)],
                          capture_output=True, text=True, timeout=300, env=dict(os.environ))
    lines = (done.stdout.strip() or done.stderr.strip() or "-").splitlines()
    return done.returncode, lines[-1]


def test_a_cell_index_beyond_q_is_refused_before_the_kernel_writes_there(tmp_path, paper):
    agent, _ = paper
    data = crafted(agent, array_changes={"prev_cell": np.full(3, 10 ** 9), "has_prev": np.ones(3, dtype=bool)})
    assert in_child(tmp_path, data) == (0, "crafted: field 'prev_cell' holds 1000000000, expected below 20")


def test_a_replay_counter_beyond_its_rows_is_refused(tmp_path, dqfd):
    agent, _ = dqfd
    added = int(read_checkpoint(agent.checkpoint_bytes(), "good")[1]["demos_added"][0])
    data = crafted(agent, array_changes={"demos_added": np.array([added + 10 ** 6])})
    assert in_child(tmp_path, data) == (0, f"crafted: field 'demos_states' has shape ({added}, 72), expected "
                                           f"({DEMO_CAPACITY}, 72)")  # a full ring of demonstrations


PAPER_CASES = [
    ({"q": np.full((20, 3), np.nan)}, {}, (), "field 'q' is not finite everywhere"),
    ({"q": np.zeros((21, 3))}, {}, (), "field 'q' has shape (21, 3), expected (20, 3)"),
    ({"q": np.zeros((20, 3), dtype=np.float32)}, {}, (), "field 'q' has dtype float32, expected float64"),
    ({}, {}, ("q",), "field 'q' is missing"),
    ({"generators": np.full((20, 72), np.nan)}, {}, (), "field 'generators' is not finite everywhere"),
    ({"generators": np.zeros((7, 72))}, {}, (), "field 'generators' has 7 rows, expected 0 (no partition yet) "
                                              "or m = 20"),
    ({"actions": np.array([0, 1, 3])}, {}, (), "field 'actions' holds 3, expected below 3"),
    ({"prev_action": np.array([0, -1, 2])}, {}, (), "field 'prev_action' holds -1, below 0"),
    ({"has_prev": np.ones(3, dtype=np.int64)}, {}, (), "field 'has_prev' has dtype int64, expected bool"),
    ({"targets": np.array([1, 2])}, {}, (), "field 'targets' has shape (2,), expected (3,)"),
    ({"extra": np.zeros(1)}, {}, (), "fields ['extra'] are no fields of this checkpoint"),
    ({}, {"step": -5}, (), "field 'step' is -5, expected an integer in [0, 2^62]"),
    ({}, {"step": 10}, (), "field 'schedule.phase_start_step' is 239, expected an integer in [0, 10]"),
    ({}, {"state_size": "72"}, (), "field 'state_size' is '72', expected an integer in [1, 2^62]"),
    ({}, {"rng": {"bit_generator": "PCG64", "state": {"state": 1, "inc": 2}, "has_uint32": 0, "uinteger": 0}},
     (), "field 'rng' is not a PCG64 generator state"),
    ({}, {"boat_names": ["teacher", 7, "robot2"]}, (), "field 'boat_names' is not a list of names"),
    ({}, {"boat_names": ["teacher", "teacher", "robot2"]}, (),
     "boat names must be non-empty and distinct, got ['teacher', 'teacher', 'robot2']"),
    ({}, {}, ("schedule",), "the sail_agent.checkpoint header lacks ['schedule'] or has unknown []"),
]


@pytest.mark.parametrize("arrays, header, drop, message", PAPER_CASES)
def test_crafted_fields_of_the_paper_learner_are_refused_naming_the_field(paper, arrays, header, drop, message):
    agent, world = paper
    with pytest.raises(CheckpointInvalid) as info:
        load_and_step(crafted(agent, header, arrays, drop), world)
    assert str(info.value) == f"crafted: {message}"


DQFD_CASES = [
    ({"net_w1": np.zeros((72, 9))}, {}, "field 'net_w1' has shape (72, 9), expected (72, 8)"),
    ({"target_net_b2": np.array([0.0, np.inf, 0.0])}, {}, "field 'target_net_b2' is not finite everywhere"),
    ({"net_v_w2": np.full((8, 3), -1.0)}, {}, "field 'net_v_w2' holds -1.0, below 0.0"),
    ({"net_started_frames": np.array([2, 300])}, {}, "field 'net_started_frames' says started = 2, expected 0 or 1"),
    ({"robots_actions": np.full(50, 7)}, {}, "field 'robots_actions' holds 7, expected below 3"),
    ({"demos_rewards": np.zeros(3)}, {}, "field 'demos_rewards' has shape (3,), expected ("),
    ({"prev_state": np.full((3, 72), np.nan)}, {}, "field 'prev_state' is not finite everywhere"),
    ({}, {"learner_rng": None}, "field 'learner_rng' is not a PCG64 generator state"),
    ({}, {"config": "dqfd"}, "field 'config' is not a mapping"),
]


@pytest.mark.parametrize("arrays, header, message", DQFD_CASES)
def test_crafted_fields_of_the_dqfd_learner_are_refused_naming_the_field(dqfd, arrays, header, message):
    agent, world = dqfd
    with pytest.raises(CheckpointInvalid) as info:
        load_and_step(crafted(agent, header, arrays), world)
    assert message in str(info.value)


def test_crafted_config_values_are_refused_naming_the_value(paper):
    agent, world = paper
    config = agent.config.as_dict()
    for change, message in (({"alpha": "0.1"}, "field 'config.alpha' is '0.1', not of type float"),
                            ({"m": 20.0}, "field 'config.m' is 20.0, not of type int"),
                            ({"alpha": 2.0}, "field 'config': invalid AgentConfig: alpha = 2.0 must be in [0, 1]"),
                            ({"colour": "red"}, "field 'config' lacks [] or has unknown ['colour']")):
        with pytest.raises(CheckpointInvalid) as info:
            load_and_step(crafted(agent, {"config": {**config, **change}}), world)
        assert str(info.value) == f"crafted: {message}"


def _zip_with(members: dict[str, bytes], compression=zipfile.ZIP_STORED) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=compression) as z:
        for name, data in members.items():
            z.writestr(name, data)
    return buffer.getvalue()


def _npy(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array, allow_pickle=False)
    return buffer.getvalue()


def test_a_member_declaring_more_than_it_holds_is_refused_unallocated():
    declared = np.lib.format.header_data_from_array_1_0(np.zeros(4))
    declared["shape"] = (10 ** 12,)  # 8 TB of float64, in a member of 32 data bytes
    head = io.BytesIO()
    np.lib.format.write_array_header_1_0(head, declared)
    data = _zip_with({"q.npy": head.getvalue() + b"\0" * 32})
    with pytest.raises(CheckpointCorrupt, match="^big: entry 'q.npy' declares shape \\(1000000000000,\\) of float64, "
                                                "which is not the 160 bytes it holds$"):
        SharedAgent.load(data, label="big")


def test_a_compressed_member_and_a_non_number_header_are_refused():
    data = _zip_with({"q.npy": _npy(np.zeros(4))}, zipfile.ZIP_DEFLATED)
    with pytest.raises(CheckpointCorrupt, match="^zip: entry 'q.npy' is compressed"):
        SharedAgent.load(data, label="zip")
    header = np.frombuffer(b'{"format": "sail_agent.checkpoint", "version": 2, "step": NaN}', dtype=np.uint8)
    data = _zip_with({"header.npy": _npy(header), "sha256.npy": _npy(np.zeros(64, dtype=np.uint8))})
    with pytest.raises(CheckpointCorrupt, match="^nan: header is not valid JSON: NaN is not a number JSON allows"):
        SharedAgent.load(data, label="nan")


def test_stale_temporary_files_beside_the_checkpoint_are_removed_at_start(tmp_path, paper):
    agent, _ = paper
    path = tmp_path / "agent.npz"
    agent.save(path)
    stale = [tmp_path / ".agent.npz.k3j_x9Qa.tmp", tmp_path / ".agent.npz.00000000.tmp"]
    kept = [tmp_path / ".agent.npz.short.tmp", tmp_path / ".other.npz.k3j_x9Qa.tmp", tmp_path / "agent.npz.tmp"]
    for p in stale + kept:
        p.write_bytes(b"part of a checkpoint")
    resumed = Checkpoints(str(path), 100, resume=True).start(agent.config, BOATS, ["teacher"], 72)
    assert resumed.step_count == agent.step_count
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["agent.npz"] + [p.name for p in kept])


# --- property: crafted checkpoints either load and step, or are refused with CheckpointError ------------------

ODD_VALUES = (None, -5, -1, 0, 1, 3, 10 ** 9, 2 ** 62, 10 ** 30, -1.5, 0.5, 1e308, "x", [], {}, True, [1, 2])
ODD_NUMBERS = (-5, -1, 0, 3, 10 ** 9, 2 ** 62 - 1, -(2 ** 63), np.nan, np.inf, -np.inf, 1e308)
DTYPES = (np.int64, np.int32, np.float64, np.float32, np.bool_, np.uint8, np.complex128)


@st.composite
def mutations(draw, header: dict, arrays: dict):
    """(header, arrays) with one field dropped, added, retyped, reshaped or given odd values."""
    header, arrays = dict(header), dict(arrays)
    if draw(st.booleans()):
        key = draw(st.sampled_from(sorted(header)))
        op = draw(st.sampled_from(("drop", "value", "extra", "config", "schedule")))
        if op == "drop":
            del header[key]
        elif op == "value":
            header[key] = draw(st.sampled_from(ODD_VALUES))
        elif op == "extra":
            header["unexpected"] = draw(st.sampled_from(ODD_VALUES))
        else:
            part = dict(header[op])
            part[draw(st.sampled_from(sorted(part)))] = draw(st.sampled_from(ODD_VALUES))
            header[op] = part
        return header, arrays
    name = draw(st.sampled_from(sorted(arrays)))
    a = arrays[name].copy()
    op = draw(st.sampled_from(("drop", "number", "dtype", "shape", "extra")))
    if op == "drop":
        del arrays[name]
    elif op == "number" and a.size:
        value = draw(st.sampled_from(ODD_NUMBERS))
        with np.errstate(invalid="ignore", over="ignore"):
            a.flat[draw(st.integers(0, a.size - 1))] = value if np.issubdtype(a.dtype, np.floating) else \
                np.array(value).astype(a.dtype) if np.isfinite(value) else 0
        arrays[name] = a
    elif op == "dtype":
        with np.errstate(invalid="ignore", over="ignore"):
            arrays[name] = a.astype(draw(st.sampled_from(DTYPES)))
    elif op == "shape":
        arrays[name] = draw(st.sampled_from((a[:-1], np.concatenate([a, a[:1]]), a[None], a.reshape(-1),
                                             np.zeros((), a.dtype))))
    else:
        arrays["unexpected"] = a
    return header, arrays


def _check_mutations(learner: str, max_examples: int) -> None:
    agent, world = trained(learner)
    header, arrays = read_checkpoint(agent.checkpoint_bytes(), "good")

    @settings(max_examples=max_examples, deadline=None, database=None, derandomize=True,
              suppress_health_check=list(HealthCheck))
    @given(mutations(header, arrays))
    def check(mutated):
        try:
            load_and_step(encode_checkpoint(*mutated), world)
        except CheckpointError:
            pass

    check()


def crafted_checkpoints_property(max_examples: int = 300) -> None:
    """For both learners: a checkpoint with one crafted field (and a valid SHA-256) loads and steps, or is
    refused with CheckpointError; anything else fails (run in a child: a signal fails the parent test)."""
    for learner in ("paper", "dqfd"):
        _check_mutations(learner, max_examples)


def test_crafted_checkpoints_with_valid_checksums_load_and_step_or_are_refused():
    code = f"import sys; sys.path.insert(0, {str(HERE)!r}); import {Path(__file__).stem} as t; " \
           "t.crafted_checkpoints_property(); print('all examples held')"
    done = subprocess.run([sys.executable, "-X", "faulthandler", "-c", code], capture_output=True, text=True,
                          timeout=600, cwd=HERE, env=dict(os.environ))
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-5000:]
    assert done.stdout.strip().splitlines()[-1] == "all examples held"
