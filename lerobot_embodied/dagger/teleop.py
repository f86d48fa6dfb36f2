"""A human expert through LeRobot's teleoperators (keyboard, gamepad, leader arms), for HG-DAgger with a person.

:class:`TeleopExpert` wraps any connected :class:`lerobot.teleoperators.teleoperator.Teleoperator`: its
``get_action()`` dict becomes the (A,) expert action (keys in ``keys`` order, times ``scale`` plus ``offset``), and
its ``get_teleop_events()[TeleopEvents.IS_INTERVENTION]`` (keyboard_ee and gamepad report it: a movement key or the
intervention button held) says when the person has taken over. In a ``variant=human_gated`` DAgger round the learner
drives, the person takes over whenever they judge it off course, and only their takeover frames are labelled; round 0
is the person's own demonstrations. Steps are paced at the env's fps so a person can react.

The defaults fit LeRobot's ``keyboard_ee`` / ``gamepad`` teleoperators on the suite's Fetch tasks: ``delta_x``,
``delta_y``, ``delta_z`` in {-1, 0, 1} (the Fetch action's 5 cm units) and ``gripper`` in {0: close, 1: stay,
2: open}, shifted by -1 to Fetch's [-1, 1] gripper command.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

DEFAULT_KEYS: tuple[str, ...] = ("delta_x", "delta_y", "delta_z", "gripper")
HUMAN_LABELER = "human_teleop"


class TeleopExpert:
    """A LeRobot teleoperator answering as the DAgger expert.

    Args:
        teleop: a LeRobot ``Teleoperator`` (connected here when it is not yet).
        keys: the ``get_action()`` keys, in the env's action order (A of them).
        scale: per-dimension (A,) or scalar factor applied to the teleoperator's values.
        offset: per-dimension (A,) or scalar offset added after scaling (default: -1 on a ``gripper`` key).
    """

    def __init__(
        self,
        teleop,
        *,
        keys: Sequence[str] = DEFAULT_KEYS,
        scale: float | Sequence[float] = 1.0,
        offset: float | Sequence[float] | None = None,
    ):
        self.teleop = teleop
        self.keys = tuple(keys)
        a = len(self.keys)
        if offset is None:
            offset = [-1.0 if k == "gripper" else 0.0 for k in self.keys]
        self.scale = np.broadcast_to(np.asarray(scale, dtype=np.float32), (a,)).copy()  # (A,)
        self.offset = np.broadcast_to(np.asarray(offset, dtype=np.float32), (a,)).copy()  # (A,)
        if not getattr(teleop, "is_connected", False):
            teleop.connect()

    def action(self) -> np.ndarray:
        """The person's current command as an (A,) float32 action."""
        raw = self.teleop.get_action()
        missing = [k for k in self.keys if k not in raw]
        if missing:
            raise ValueError(
                f"teleoperator {type(self.teleop).__name__} gives keys {sorted(raw)} but not {missing}; set "
                f"teleop_keys= to its action keys in the env's action order."
            )
        values = np.array([float(raw[k]) for k in self.keys], dtype=np.float32)
        return values * self.scale + self.offset  # (A,)

    def intervening(self) -> bool:
        """Whether the person is taking over now (the teleoperator's IS_INTERVENTION event; False without one)."""
        from lerobot.teleoperators.utils import TeleopEvents

        events = getattr(self.teleop, "get_teleop_events", None)
        if events is None:
            return False
        return bool(events().get(TeleopEvents.IS_INTERVENTION, False))

    def close(self) -> None:
        """Disconnect the teleoperator."""
        if getattr(self.teleop, "is_connected", False):
            self.teleop.disconnect()
