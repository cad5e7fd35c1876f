"""A run's checkpoints: start fresh or resume from the file, write it every ``interval_steps`` frames."""

from __future__ import annotations

import os

from sail_agent.core.agent import SharedAgent
from sail_agent.core.checkpoint import remove_stale_temporaries
from sail_agent.core.config import AgentConfig


class Checkpoints:
    """Where and when a run writes its checkpoint, and whether it starts from it (``path`` '' = none)."""

    def __init__(self, path: str, interval_steps: int = 0, resume: bool = False):
        self.path = str(path)
        self.interval_steps = int(interval_steps)
        self.resume = bool(resume)

    @property
    def resumes(self) -> bool:
        """Whether ``start`` loads the file (resume is set and the file exists)."""
        return self.resume and bool(self.path) and os.path.exists(self.path)

    def start(self, config: AgentConfig, boat_names, teacher_boats, state_size: int) -> SharedAgent:
        """The run's agent: loaded from the file when it ``resumes`` (it must match every expectation,
        else CheckpointError naming the values), else new. Temporary files a killed writer left beside
        the checkpoint are deleted first."""
        if self.path:
            remove_stale_temporaries(self.path)
        if self.resumes:
            return SharedAgent.load(self.path, config, boat_names, teacher_boats, state_size)
        return SharedAgent(config, boat_names, teacher_boats, state_size)

    def due(self, step: int) -> bool:
        """Whether frame ``step`` ends an interval."""
        return bool(self.path) and self.interval_steps > 0 and step % self.interval_steps == 0

    def save(self, agent: SharedAgent) -> tuple[bool, str]:
        """Write the checkpoint now; (success, message)."""
        if not self.path:
            return False, "no checkpoint_path set"
        try:
            agent.save(self.path)
        except OSError as exc:
            return False, f"checkpoint to {self.path} failed: {exc}"
        return True, f"saved step {agent.step_count} to {self.path}"
