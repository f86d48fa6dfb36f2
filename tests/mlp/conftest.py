"""Fixtures of the mlp tests: FetchReach-v4 expert demos recorded with `lerobot_embodied.record` (once per session)."""

from pathlib import Path

import pytest


def _record(root: Path, repo_id: str, episodes: int, seed: int) -> Path:
    from lerobot.envs.configs import EnvConfig

    from lerobot_embodied.plugins import register_plugins
    from lerobot_embodied.record import RecordDemosConfig, record_demos

    register_plugins()
    env_cfg = EnvConfig.get_choice_class("fetch")(task="FetchReach-v4")
    cfg = RecordDemosConfig(env=env_cfg, episodes=episodes, repo_id=repo_id, root=str(root), seed=seed)
    out, _ = record_demos(cfg)
    return Path(out)


@pytest.fixture(scope="session")
def reach_demos_2(tmp_path_factory) -> tuple[str, Path]:
    """(repo_id, root) of 2 FetchReach-v4 expert episodes (seeds 0, 1)."""
    repo_id = "local/mlp_reach2"
    return repo_id, _record(tmp_path_factory.mktemp("mlp_data") / "reach2", repo_id, episodes=2, seed=0)


@pytest.fixture(scope="session")
def reach_demos_20(tmp_path_factory) -> tuple[str, Path]:
    """(repo_id, root) of 20 FetchReach-v4 expert episodes (seeds 100..119)."""
    repo_id = "local/mlp_reach20"
    return repo_id, _record(tmp_path_factory.mktemp("mlp_data") / "reach20", repo_id, episodes=20, seed=100)
