"""Checkpoints: exact resume, atomic writes, and refusal of corrupt, foreign and mismatched files."""

import hashlib
from pathlib import Path

from agent_toy import RingWorld, in_paper_world, run
import numpy as np
import pytest
from sail_agent.core import (
    AgentConfig,
    CheckpointCorrupt,
    CheckpointError,
    CheckpointForeign,
    CheckpointMismatch,
    Phase,
    SharedAgent,
)

BOATS = ["teacher", "robot1", "robot2"]
CONFIG = in_paper_world(AgentConfig(m=20, teach_rounds=2, anchor_steps=150, total_steps=900, measure_every_steps=50,
                                    seed=3))
N = 800


def _uninterrupted(config=CONFIG):
    agent = SharedAgent(config, BOATS, ["teacher"], 72)
    run(agent, RingWorld(3), N)
    return agent


@pytest.fixture(scope="module")
def reference():
    return _uninterrupted()


@pytest.mark.parametrize("discretiser", ["random", "kmeans"])
def test_resume_at_any_phase_gives_the_same_run(tmp_path, discretiser):
    config = AgentConfig(**{**CONFIG.as_dict(), "discretiser": discretiser})
    reference = _uninterrupted(config)
    phases_seen = set()
    for k in (40, 250, 460, 610):  # RECORD, TEACH, ANCHOR, and later
        world = RingWorld(3)
        first = SharedAgent(config, BOATS, ["teacher"], 72)
        run(first, world, k)
        phases_seen.add(first.phase)
        path = tmp_path / f"run_{k}.npz"
        first.save(path)
        resumed = SharedAgent.load(path, config, BOATS, ["teacher"], 72)
        del first
        run(resumed, world, N - k)  # the same world object continues: it is driven by the agent's actions
        assert resumed.step_count == N
        np.testing.assert_array_equal(resumed.q, reference.q)
        np.testing.assert_array_equal(resumed.discretiser.generators, reference.discretiser.generators)
        np.testing.assert_array_equal(resumed.measurements.summed_reward, reference.measurements.summed_reward)
        assert resumed.schedule.history == reference.schedule.history
        assert resumed.rng.bit_generator.state == reference.rng.bit_generator.state
    assert {Phase.RECORD, Phase.TEACH, Phase.ANCHOR} <= phases_seen
    assert np.count_nonzero(reference.q) > 0


def test_write_is_atomic_and_leaves_no_temporary_files(tmp_path, reference):
    path = tmp_path / "sub" / "agent.npz"
    reference.save(path)
    reference.save(path)  # overwrite by rename
    assert [p.name for p in path.parent.iterdir()] == ["agent.npz"]
    loaded = SharedAgent.load(path)
    np.testing.assert_array_equal(loaded.q, reference.q)
    assert loaded.config == reference.config and loaded.step_count == reference.step_count


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _corrupt_variants(tmp_path: Path, good: Path):
    data = good.read_bytes()
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(data[: len(data) // 2])
    flipped = tmp_path / "flipped.npz"
    b = bytearray(data)
    q_at = data.find(b"q.npy")  # a byte inside the Q-table's payload, past its local header
    b[q_at + 200] ^= 0xFF
    flipped.write_bytes(bytes(b))
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, q=np.zeros((20, 3)))
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"this is not a checkpoint\n" * 10)
    tampered = tmp_path / "tampered.npz"  # a valid zip whose Q-table no longer matches its SHA-256
    with np.load(good) as npz:
        contents = {name: npz[name] for name in npz.files}
    contents["q"] = contents["q"] + 1.0
    np.savez(tampered, **contents)
    return [(truncated, CheckpointCorrupt, "truncated"), (flipped, CheckpointCorrupt, "CRC"),
            (tampered, CheckpointCorrupt, "SHA-256 mismatch"),
            (foreign, CheckpointForeign, "not a sail_agent.checkpoint"), (garbage, CheckpointCorrupt, "truncated")]


def test_corrupt_and_foreign_files_are_refused_and_left_untouched(tmp_path, reference):
    good = tmp_path / "good.npz"
    reference.save(good)
    for path, error, words in _corrupt_variants(tmp_path, good):
        before = _digest(path)
        with pytest.raises(error, match=words) as info:
            SharedAgent.load(path, CONFIG, BOATS, ["teacher"], 72)
        assert str(path) in str(info.value)
        assert _digest(path) == before


@pytest.mark.parametrize("expectation, words", [
    ({"config": AgentConfig(**{**CONFIG.as_dict(), "m": 50})}, "m = 20 in the file, 50 expected"),
    ({"state_size": 70}, "state size 72 in the file, 70 expected"),
    ({"boat_names": ["teacher", "robot1"]}, "boats"),
    ({"teacher_boats": ["robot1"]}, "teacher boats"),
    ({"config": AgentConfig(**{**CONFIG.as_dict(), "alpha": 0.01})}, "alpha = 0.001 in the file, 0.01 expected"),
])
def test_mismatched_checkpoints_are_refused_naming_the_mismatch(tmp_path, reference, expectation, words):
    path = tmp_path / "agent.npz"
    reference.save(path)
    before = _digest(path)
    kwargs = {"config": CONFIG, "boat_names": BOATS, "teacher_boats": ["teacher"], "state_size": 72, **expectation}
    with pytest.raises(CheckpointMismatch, match=words):
        SharedAgent.load(path, **kwargs)
    assert _digest(path) == before
    assert issubclass(CheckpointMismatch, CheckpointError)


def test_evaluate_and_total_steps_may_change_on_resume(tmp_path, reference):
    path = tmp_path / "agent.npz"
    reference.save(path)
    config = AgentConfig(**{**CONFIG.as_dict(), "evaluate": True, "total_steps": 5000})
    agent = SharedAgent.load(path, config, BOATS, ["teacher"], 72)
    assert agent.phase is Phase.EVALUATE and agent.config.total_steps == 5000
    np.testing.assert_array_equal(agent.q, reference.q)


def test_evaluate_from_a_recording_checkpoint_is_refused(tmp_path):
    agent = SharedAgent(CONFIG, BOATS, ["teacher"], 72)
    run(agent, RingWorld(3), 10)
    path = tmp_path / "early.npz"
    agent.save(path)
    with pytest.raises(CheckpointMismatch, match="still recording"):
        SharedAgent.load(path, AgentConfig(**{**CONFIG.as_dict(), "evaluate": True}))


def test_evaluate_may_act_for_other_boats_with_the_shared_q_table(tmp_path, reference):
    path = tmp_path / "agent.npz"
    reference.save(path)
    evaluate = AgentConfig(**{**CONFIG.as_dict(), "evaluate": True})
    agent = SharedAgent.load(path, evaluate, ["boat7"], [], 72)
    assert agent.boat_names == ("boat7",) and agent.phase is Phase.EVALUATE
    np.testing.assert_array_equal(agent.q, reference.q)
    np.testing.assert_array_equal(agent.discretiser.generators, reference.discretiser.generators)
    assert not agent.has_prev.any() and agent.targets.tolist() == [0]  # fresh per-boat memory
    ranked = np.sort(agent.q, axis=1)
    for cell in np.flatnonzero(ranked[:, -1] > ranked[:, -2])[:10]:  # cells with one best action
        decision = agent.step(agent.discretiser.generators[cell][None], np.zeros(1), np.zeros(1, dtype=np.int64))
        assert decision.actions[0] == np.argmax(reference.q[cell])


def test_other_boats_are_refused_unless_evaluating(tmp_path, reference):
    path = tmp_path / "agent.npz"
    reference.save(path)
    with pytest.raises(CheckpointMismatch, match=r"boats \['teacher', 'robot1', 'robot2'\] in the file, "
                                                 r"\['boat7'\] expected \(other boats only to evaluate\)"):
        SharedAgent.load(path, CONFIG, ["boat7"], [], 72)
