"""Receding-horizon diffusion policy (work in progress)."""
