"""The paper's semi-autonomous schedule (section 5) as a small state machine over steps and targets.

RECORD (teacher sails ``record_rounds`` round(s), robots anchored, states recorded) -> TEACH
(robots released; ``teach_rounds`` teacher rounds) -> ANCHOR (``anchor_steps`` frames, teacher
anchored) -> TEACH -> ANCHOR ... and DONE once ``total_steps`` frames have passed. A round is
``targets_per_round`` targets (the world's: one visit of each target of the course), a target
being a reward >= ``target_reward``, so no event topic is needed. Counting targets since the
phase began makes a round that an ANCHOR phase interrupts count in the next TEACH. RECORD also
waits for at least m recorded states, so the partition can be built.
"""

from __future__ import annotations

from dataclasses import dataclass

from sail_agent.core.config import AgentConfig, Phase


@dataclass(frozen=True)
class PhaseChange:
    """One transition of the schedule, at the frame ``step`` (frames since start)."""

    step: int
    previous: Phase
    phase: Phase
    reason: str

    def __str__(self) -> str:
        return f"step {self.step}: {self.previous.value} -> {self.phase.value} ({self.reason})"


class Schedule:
    """Which phase the procedure is in; ``advance`` once per frame."""

    def __init__(self, config: AgentConfig):
        self.config = config
        self.phase = Phase.RECORD
        self.phase_start_step = 0
        self.phase_start_targets = 0
        self.history: list[PhaseChange] = []

    def state(self) -> dict:
        """The counters a checkpoint needs."""
        return {"phase": self.phase.value, "phase_start_step": self.phase_start_step,
                "phase_start_targets": self.phase_start_targets,
                "history": [[c.step, c.previous.value, c.phase.value, c.reason] for c in self.history]}

    def restore(self, state: dict) -> None:
        """Undo ``state()``."""
        self.phase = Phase(state["phase"])
        self.phase_start_step = int(state["phase_start_step"])
        self.phase_start_targets = int(state["phase_start_targets"])
        self.history = [PhaseChange(int(s), Phase(p), Phase(n), r) for s, p, n, r in state["history"]]

    def teacher_rounds_in_phase(self, teacher_targets: int) -> int:
        """Teacher rounds completed since the current phase began."""
        return (teacher_targets - self.phase_start_targets) // self.config.targets_per_round

    def progress(self, step: int, teacher_targets: int) -> dict:
        """Where the schedule stands, for a teacher's display: the phase, the frame, the teacher's rounds in the
        whole run and those it still has to sail before its boat is next anchored (0 unless RECORD or TEACH),
        the frames left of an ANCHOR phase, and whether the robots sail on their own (ANCHOR, DONE)."""
        c, phase = self.config, self.phase
        in_phase = self.teacher_rounds_in_phase(teacher_targets)
        left = {Phase.RECORD: c.record_rounds - in_phase + c.teach_rounds, Phase.TEACH: c.teach_rounds - in_phase}
        anchor_left = c.anchor_steps - (step - self.phase_start_step) if phase is Phase.ANCHOR else 0
        return {"phase": phase.value, "step": step, "teacher_rounds": teacher_targets // c.targets_per_round,
                "teacher_rounds_left": max(0, left.get(phase, 0)), "anchor_steps_left": max(0, anchor_left),
                "released": phase in (Phase.ANCHOR, Phase.DONE)}

    def advance(self, step: int, teacher_targets: int, recorded_states: int) -> PhaseChange | None:
        """Move to the next phase if this frame ends the current one; return the change or None.

        ``step`` counts frames since start (this one included), ``teacher_targets`` the
        targets the teacher(s) entered so far, ``recorded_states`` the states recorded.
        """
        c = self.config
        phase = self.phase
        if phase is Phase.DONE:
            return None
        new, reason = None, ""
        if step >= c.total_steps:
            new, reason = Phase.DONE, f"total_steps {c.total_steps} reached"
        elif phase is Phase.RECORD:
            rounds = self.teacher_rounds_in_phase(teacher_targets)
            if rounds >= c.record_rounds and recorded_states >= c.m:
                new, reason = Phase.TEACH, f"teacher sailed {rounds} round(s); {recorded_states} states recorded"
        elif phase is Phase.TEACH:
            rounds = self.teacher_rounds_in_phase(teacher_targets)
            if rounds >= c.teach_rounds:
                new, reason = Phase.ANCHOR, f"teacher sailed {rounds} round(s)"
        elif phase is Phase.ANCHOR:
            if step - self.phase_start_step >= c.anchor_steps:
                new, reason = Phase.TEACH, f"{step - self.phase_start_step} anchored steps"
        if new is None:
            return None
        change = PhaseChange(step, phase, new, reason)
        self.phase = new
        self.phase_start_step = step
        self.phase_start_targets = teacher_targets
        self.history.append(change)
        return change
