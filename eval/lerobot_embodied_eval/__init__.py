"""Statistics for robot policy evaluation (work in progress)."""
