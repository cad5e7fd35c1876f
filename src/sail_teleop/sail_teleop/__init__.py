"""The human teacher's keyboard teleop and a scripted tacking teacher (autopilot)."""
