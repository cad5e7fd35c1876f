"""The node graph runner, the headless experiment (sail-experiment) and its report (sail-report)."""
