"""Fetch's named cameras: ``observation.images.<name>`` keys, shapes, the views, and LeRobot's env preprocessing."""

from __future__ import annotations

import numpy as np
import pytest

SIZE = 16


@pytest.fixture(scope="module")
def three_cams():
    from lerobot_env_embodied.fetch import FetchTaskEnv

    env = FetchTaskEnv("FetchPush-v4", obs_type="pixels_agent_pos", observation_height=SIZE,
                       observation_width=SIZE, cameras=["front", "side", "wrist"])  # fmt: skip
    yield env
    env.close()


def test_each_named_camera_gives_one_frame_of_the_image_size(three_cams):
    obs, _ = three_cams.reset(seed=0)
    assert list(obs["pixels"]) == ["front", "side", "wrist"]
    for frame in obs["pixels"].values():
        assert frame.shape == (SIZE, SIZE, 3) and frame.dtype == np.uint8
    assert three_cams.observation_space.contains(obs)
    assert obs["agent_pos"].shape == (10,) and obs["environment_state"].shape == (15,)
    assert not np.array_equal(obs["pixels"]["front"], obs["pixels"]["side"])  # two different views


def test_front_is_the_single_cameras_view():
    """``front`` renders exactly the frame the legacy single camera (``observation.image``) renders."""
    from lerobot_env_embodied.fetch import FetchTaskEnv

    legacy = FetchTaskEnv("FetchReach-v4", obs_type="pixels_agent_pos", observation_height=SIZE,
                          observation_width=SIZE)  # fmt: skip
    named = FetchTaskEnv("FetchReach-v4", obs_type="pixels_agent_pos", observation_height=SIZE,
                         observation_width=SIZE, cameras=["front"])  # fmt: skip
    try:
        a, _ = legacy.reset(seed=3)
        b, _ = named.reset(seed=3)
        assert isinstance(a["pixels"], np.ndarray)
        np.testing.assert_array_equal(a["pixels"], b["pixels"]["front"])
    finally:
        legacy.close()
        named.close()


def test_wrist_camera_moves_with_the_gripper(three_cams):
    from lerobot_env_embodied.fetch import FETCH_CAMERAS

    obs0, _ = three_cams.reset(seed=1)
    for _ in range(5):
        obs1, *_ = three_cams.step(np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32))
    grip = obs1["agent_pos"][:3].astype(np.float64)
    assert np.linalg.norm(grip - obs0["agent_pos"][:3]) > 0.05  # the gripper moved
    lookat = three_cams._mjv_cameras["wrist"].lookat
    np.testing.assert_allclose(lookat, grip + np.asarray(FETCH_CAMERAS["wrist"]["lookat"]), atol=1e-6)
    np.testing.assert_allclose(three_cams._mjv_cameras["side"].lookat, FETCH_CAMERAS["side"]["lookat"])


@pytest.mark.parametrize(
    ("cameras", "match"),
    [(["front", "top"], r"Unknown Fetch camera\(s\) \['top'\].*front"), ([], "names no camera"),
     (["side", "side"], "repeats")],
)  # fmt: skip
def test_bad_camera_lists_are_refused_with_the_fix(cameras, match):
    from lerobot_env_embodied import FetchEnv

    with pytest.raises(ValueError, match=match):
        FetchEnv(task="FetchReach-v4", obs_type="pixels_agent_pos", cameras=cameras)


def test_config_maps_each_camera_to_observation_images_and_keeps_the_single_camera_default():
    from lerobot.utils.constants import OBS_IMAGE, OBS_IMAGES
    from lerobot_env_embodied import FetchEnv

    default = FetchEnv(task="FetchReach-v4", obs_type="pixels_agent_pos")
    assert "pixels" in default.features and default.features_map["pixels"] == OBS_IMAGE
    assert default.gym_kwargs["cameras"] is None
    cfg = FetchEnv(task="FetchReach-v4", obs_type="pixels_agent_pos", cameras="[front,wrist]")  # CLI spelling
    assert cfg.cameras == ["front", "wrist"]
    assert [k for k in cfg.features if k.startswith("pixels")] == ["pixels/front", "pixels/wrist"]
    assert cfg.features_map["pixels/wrist"] == f"{OBS_IMAGES}.wrist"
    assert cfg.gym_kwargs["cameras"] == ["front", "wrist"]
    state = FetchEnv(task="FetchReach-v4", cameras=["front"])  # cameras do nothing without pixels
    assert not any(k.startswith("pixels") for k in state.features)


def test_lerobot_env_preprocessing_gives_observation_images_per_camera():
    """Through LeRobot's own make_env + preprocess_observation: (B, C, H, W) float per camera."""
    from lerobot.envs.factory import make_env
    from lerobot.envs.utils import preprocess_observation
    from lerobot_env_embodied import FetchEnv

    cfg = FetchEnv(task="FetchReach-v4", obs_type="pixels_agent_pos", observation_height=SIZE,
                   observation_width=SIZE, cameras=["front", "side"])  # fmt: skip
    envs = make_env(cfg, n_envs=2, use_async_envs=False)
    vec = next(iter(next(iter(envs.values())).values()))
    try:
        obs, _ = vec.reset(seed=[0, 1])
        batch = preprocess_observation(obs)
    finally:
        vec.close()
    assert batch["observation.images.front"].shape == (2, 3, SIZE, SIZE)
    assert batch["observation.images.side"].shape == (2, 3, SIZE, SIZE)
    assert "observation.image" not in batch and batch["observation.state"].shape == (2, 10)


def test_shadows_change_the_frame():
    from lerobot_env_embodied.fetch import FetchTaskEnv

    frames = []
    for shadows in (False, True):
        env = FetchTaskEnv("FetchPush-v4", obs_type="pixels_agent_pos", observation_height=32,
                           observation_width=32, cameras=["side"], shadows=shadows)  # fmt: skip
        try:
            frames.append(env.reset(seed=0)[0]["pixels"]["side"])
        finally:
            env.close()
    assert not np.array_equal(*frames)
