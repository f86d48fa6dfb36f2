"""A recovering push expert: a stateless vector field in the block/goal frame (FetchPush-v4).

The scripted push expert (:func:`lerobot_env_embodied.fetch.fetch_expert_action` with ``expert="scripted"``)
recovers by restarting: low behind the block, a lateral offset of 1.5 cm switches its label from "push" to "lift",
so its labels teach retreat rather than correction, and they jump wherever its rules switch. This field instead
gives a label that changes smoothly with the state everywhere away from contact, so a learner that drifts gets a
label that corrects the drift:

* polar coordinates of the gripper about the block, angle ``theta`` measured from the push point (the side of the
  block facing away from the goal, ``theta = 0``) and horizontal distance ``r``;
* tangential motion takes ``theta`` to 0 (around the block, the shorter way), radial motion takes ``r`` to a
  radius that shrinks from the safe radius ``R_SAFE`` (clear of the block) to the contact radius ``R_CONTACT`` as
  ``theta`` nears 0;
* height: the gripper works at the block's height and is held ``HOVER`` above it only while it is over the
  block's footprint and not behind it, so it never lifts and re-descends to recover;
* push: in contact behind the block, move along the block-to-goal line, fading to zero as the block nears the
  goal (``theta`` keeps re-aligning the gripper while the block drifts, so pushing and correcting are one field).

Every weight is a smoothstep, so the field is continuous everywhere (straight in front of the block, where
either way around is as short, circling slows to a stop over a narrow band; any offset leaves it). Inputs and the output are those of the
scripted expert: positions in metres, an action (4,) in [-1, 1] (5 cm per unit; the gripper entry is 0).
"""

from __future__ import annotations

import numpy as np

#: Distance of the gripper centre from the block centre when it touches the block's side (m).
R_CONTACT = 0.05
#: Radius at which the gripper circles the block clear of it (m).
R_SAFE = 0.085
#: Height above the block centre while over its footprint and not behind it (m).
HOVER = 0.05
#: Largest commanded displacement per step (m) while circling / approaching, and while pushing.
V_MOVE, V_PUSH = 0.035, 0.025
#: The block is left alone within this distance of the goal; pushing fades in over the next FADE metres.
GOAL_HOLD, FADE = 0.015, 0.02
#: Width (rad) of the band straight in front of the block over which circling slows to a stop at theta = +-pi.
FRONT = 0.3


def smoothstep(x: np.ndarray | float, lo: float, hi: float) -> np.ndarray | float:
    """0 below ``lo``, 1 above ``hi``, a C1 cubic between."""
    t = np.clip((np.asarray(x, dtype=np.float64) - lo) / (hi - lo), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _cap(v: np.ndarray, vmax: float) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v if n <= vmax else v * (vmax / n)


def push_field_action(grip: np.ndarray, obj: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """The recovering expert's action for FetchPush-v4.

    Args:
        grip: gripper position (3,) in metres (``agent_pos[0:3]``).
        obj: block position (3,) (``environment_state[0:3]``).
        goal: goal position (3,) (``environment_state[-3:]``).

    Returns:
        action float32 (4,) in [-1, 1]: displacement in units of 5 cm, gripper 0.
    """
    grip, obj, goal = (np.asarray(x, dtype=np.float64) for x in (grip, obj, goal))
    to_goal = goal[:2] - obj[:2]
    dist = float(np.linalg.norm(to_goal))
    d = to_goal / dist if dist > 1e-9 else np.array([1.0, 0.0])  # push direction (2,)
    perp = np.array([-d[1], d[0]])
    rel = grip[:2] - obj[:2]  # (2,)
    a, b = float(rel @ -d), float(rel @ perp)  # coordinates in the (-d, perp) frame: a > 0 behind the block
    r = float(np.hypot(a, b))
    theta = float(np.arctan2(b, a))  # 0 behind the block (the push point), +-pi in front of it
    radial = rel / r if r > 1e-9 else -d  # (2,) outward unit vector
    tangent = (-b * -d + a * perp) / r if r > 1e-9 else perp  # (2,) the direction in which theta grows

    # Right above the block theta and the outward direction are undefined: there, hover and move towards the push
    # side (-d); `centre` fades that in.
    centre = smoothstep(r, 0.0, 0.04)
    behind = centre * (1.0 - smoothstep(abs(theta), 0.25, 0.6))  # 1 within ~15 degrees of the push point
    fade = smoothstep(dist, GOAL_HOLD, GOAL_HOLD + FADE)  # 0 when the block is at the goal

    # Circle (tangential) and approach (radial): the target radius shrinks to contact only behind the block.
    r_target = R_CONTACT + (R_SAFE - R_CONTACT) * (1.0 - behind * fade)
    # The way around: the shorter one, at full speed from 0.5 rad on; straight in front of the block both ways are
    # as short, so the speed falls smoothly to 0 over the last FRONT rad (continuous; any other offset escapes it).
    way = np.clip(theta / 0.5, -1.0, 1.0) * (1.0 - smoothstep(abs(theta), np.pi - FRONT, np.pi))
    v_tan = -way * V_MOVE * centre * tangent
    v_rad = centre * np.clip(0.6 * (r_target - r), -V_MOVE, V_MOVE) * radial + (1.0 - centre) * V_MOVE * -d
    v_xy = v_tan + v_rad
    # Push: in contact behind the block, along the block-to-goal line.
    contact = 1.0 - smoothstep(r - R_CONTACT, 0.0, 0.025)
    v_xy = v_xy + behind * contact * fade * V_PUSH * d
    # Height: hover only over the block's footprint away from the push point; the block's height otherwise.
    over = 1.0 - smoothstep(r, 0.045, 0.075)
    z_target = obj[2] + HOVER * over * (1.0 - behind)
    v_z = np.clip(0.6 * (z_target - grip[2]), -V_MOVE, V_MOVE)
    v = np.array([*_cap(v_xy, V_MOVE), v_z])  # the horizontal speed capped as a whole, keeping its direction
    action = np.zeros(4)
    action[:3] = np.clip(v / 0.05, -1.0, 1.0)
    return action.astype(np.float32)
