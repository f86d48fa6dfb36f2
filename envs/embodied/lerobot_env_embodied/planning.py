"""The expert's H-step plan from the current simulator state, on a copy that is restored exactly.

``env.expert_plan(H)`` (Fetch and Obstacle envs) answers the (H, A) actions the clean expert would take over the
next H steps from where the episode is now: the expert acts at the current state, the simulator steps with that
action, and so on H - 1 times; then every byte of the MuJoCo state (``MjData``: positions, velocities, actuator
and mocap state, time, solver warm start, contacts and the derived quantities the observation reads) and the env's
own Python state are put back, so the episode goes on exactly as if no plan had been made.

What the plan rollout does not apply (it is the expert's intention at s_t under the episode's nominal dynamics):
test-time perturbations (``perturb.action_noise`` / ``perturb.shove``); no random number is drawn. Domain
randomization is part of the episode's model, so the plan sees it. The rollout continues past the episode's time
limit or termination (the physics is defined there), so a plan always has H real expert steps.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np


class SimSnapshot:
    """A reusable copy of one ``MjData`` (allocated once) plus named Python attributes of the env.

    Args:
        model: the env's ``MjModel``.
        data: the env's ``MjData`` (restored in place, so every reference to it stays valid).
        owner: the object whose attributes ``attrs`` are saved and restored with the physics.
        attrs: attribute names of ``owner`` that stepping changes (counters, latched flags).
    """

    def __init__(
        self, model: mujoco.MjModel, data: mujoco.MjData, owner: object = None, attrs: tuple[str, ...] = ()
    ):
        self.model = model
        self.data = data
        self.owner = owner
        self.attrs = attrs
        self._copy = mujoco.MjData(model)
        self._saved: dict[str, object] = {}

    def save(self) -> None:
        """Copy the current state (the whole ``MjData`` buffer and the attributes)."""
        mujoco.mj_copyData(self._copy, self.model, self.data)
        self._saved = {a: getattr(self.owner, a) for a in self.attrs}

    def restore(self) -> None:
        """Put back the state of the last :meth:`save`, bit for bit."""
        mujoco.mj_copyData(self.data, self.model, self._copy)
        for a, v in self._saved.items():
            setattr(self.owner, a, v)


def plan_from_snapshot(
    snapshot: SimSnapshot,
    horizon: int,
    action_dim: int,
    expert: Callable[[], np.ndarray],
    step: Callable[[np.ndarray], object],
) -> np.ndarray:
    """(H, A) float32: ``expert()`` at the current state, then ``step(action)`` and again, H times in all (H - 1
    steps); the state is restored before returning (also when the expert or the step raises).

    Raises:
        ValueError: ``horizon`` < 1 (the message says what to pass).
    """
    if not (isinstance(horizon, int | np.integer) and horizon >= 1):
        raise ValueError(
            f"expert_plan horizon must be an integer >= 1 (the learner's chunk length), got {horizon!r}."
        )
    plan = np.empty((int(horizon), action_dim), dtype=np.float32)  # (H, A)
    snapshot.save()
    try:
        for k in range(int(horizon)):
            plan[k] = expert()
            if k + 1 < horizon:
                step(plan[k])
    finally:
        snapshot.restore()
    return plan
