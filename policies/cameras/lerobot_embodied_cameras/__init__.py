"""Camera helpers shared by the suite's pixel policies (rh_diffusion, mlp); see :mod:`.cameras`."""

from .cameras import OBSERVATION_MODES, check_cameras, random_shift, select_observations

__all__ = ["OBSERVATION_MODES", "check_cameras", "random_shift", "select_observations"]
