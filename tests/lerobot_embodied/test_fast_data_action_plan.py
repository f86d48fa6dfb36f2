"""The in-memory data path's ``action_plan``: a stored per-frame (H, A) plan stands in for LeRobot's action window."""

from __future__ import annotations

import numpy as np
import pytest
import torch

FPS = 10
H, A = 4, 2


@pytest.fixture(scope="module")
def plan_root(tmp_path_factory):
    """Two episodes (5 and 3 frames); frame f's action is (f, -f), its plan row k is (100 f + k, -k)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = tmp_path_factory.mktemp("plan") / "ds"
    feats = {
        "observation.state": {"dtype": "float32", "shape": (3,), "names": None},
        "action": {"dtype": "float32", "shape": (A,), "names": None},
        "expert_plan": {"dtype": "float32", "shape": (H, A), "names": None},
    }
    ds = LeRobotDataset.create(repo_id="local/plan", fps=FPS, features=feats, root=root, use_videos=False)
    f = 0
    for length in (5, 3):
        for _ in range(length):
            plan = np.stack([[100.0 * f + k, -k] for k in range(H)]).astype(np.float32)  # (H, A)
            ds.add_frame({"observation.state": np.full(3, f, np.float32),
                          "action": np.array([f, -f], np.float32), "expert_plan": plan, "task": "t"})  # fmt: skip
            f += 1
        ds.save_episode()
    ds.finalize()
    return root


def _dataset(root, action_deltas):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ts = {"action": [d / FPS for d in action_deltas], "observation.state": [-1 / FPS, 0.0]}
    return LeRobotDataset("local/plan", root=root, delta_timestamps=ts)


def test_without_a_plan_the_batch_is_lerobots_items_plan_column_included(plan_root):
    from torch.utils.data import default_collate

    from lerobot_embodied.fast_data import InMemoryWindows

    ds = _dataset(plan_root, range(H))
    idx = list(range(len(ds)))
    got = InMemoryWindows(ds).batch(idx)
    want = default_collate([ds[i] for i in idx])
    assert got["expert_plan"].shape == (len(ds), H, A)  # the (H, A) column read back in its shape
    for key, value in want.items():
        if torch.is_tensor(value):
            torch.testing.assert_close(got[key], value, rtol=0, atol=0, msg=key)


@pytest.mark.parametrize("deltas", [list(range(H)), list(range(-1, H - 1))], ids=["0..H-1", "-1..H-2"])
def test_with_a_plan_the_future_window_is_the_stored_plan_and_never_padded(plan_root, deltas):
    from torch.utils.data import default_collate

    from lerobot_embodied.fast_data import InMemoryWindows

    ds = _dataset(plan_root, deltas)
    idx = list(range(len(ds)))
    got = InMemoryWindows(ds, action_plan="expert_plan").batch(idx)
    want = default_collate([ds[i] for i in idx])
    d = torch.tensor(deltas)
    future = d >= 0
    plans = want["expert_plan"]  # (B, H, A), LeRobot's own item access
    torch.testing.assert_close(got["action"][:, future], plans[:, d[future]], rtol=0, atol=0)  # (B, T_f, A)
    assert not got["action_is_pad"][:, future].any()
    assert want["action_is_pad"][
        :, future
    ].any()  # LeRobot pads the window at episode ends: the plan does not
    torch.testing.assert_close(got["action"][:, ~future], want["action"][:, ~future], rtol=0, atol=0)  # past
    assert torch.equal(got["action_is_pad"][:, ~future], want["action_is_pad"][:, ~future])
    assert "expert_plan" not in got
    torch.testing.assert_close(got["observation.state"], want["observation.state"], rtol=0, atol=0)


def test_plan_refusals_say_what_to_change(plan_root):
    from lerobot_embodied.fast_data import InMemoryWindows

    with pytest.raises(ValueError, match="reaches 5 steps ahead but the stored 'expert_plan' plans have 4"):
        InMemoryWindows(_dataset(plan_root, range(H + 1)), action_plan="expert_plan")
    with pytest.raises(ValueError, match=r"needs a per-frame \(H, A\) column.*labels=expert_plan"):
        InMemoryWindows(_dataset(plan_root, range(H)), action_plan="observation.state")
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    single = LeRobotDataset("local/plan", root=plan_root)  # no delta_timestamps: one action per frame
    with pytest.raises(ValueError, match=r"no action_delta_indices.*labels=window"):
        InMemoryWindows(single, action_plan="expert_plan")
