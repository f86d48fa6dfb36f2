"""DAgger around any LeRobot policy (work in progress)."""
