"""LeRobot's own plugin discovery finds every distribution of the suite (no explicit import)."""

import importlib.metadata
import subprocess
import sys

PLUGIN_DISTRIBUTIONS = {
    "lerobot_env_embodied": "env",
    "lerobot_policy_rh_diffusion": "policy",
    "lerobot_policy_dagger": "policy",
    "lerobot_policy_tok_vla": "policy",
    "lerobot_policy_mlp": "policy",
}


def test_distribution_names_use_underscores_and_match_the_import_package():
    names = {d.metadata["Name"] for d in importlib.metadata.distributions()}
    for dist in PLUGIN_DISTRIBUTIONS:
        assert dist in names, f"{dist} is not installed under its underscore name"
        files = importlib.metadata.distribution(dist).read_text("top_level.txt")
        assert files is None or dist in files.split()


def test_register_third_party_plugins_registers_our_types_in_a_fresh_process():
    code = """
import lerobot.policies, lerobot.envs.configs
from lerobot.configs.policies import PreTrainedConfig
from lerobot.envs.configs import EnvConfig
before = set(PreTrainedConfig.get_known_choices()) | set(EnvConfig.get_known_choices())
assert "fetch" not in before and "rh_diffusion" not in before, before
from lerobot.utils.import_utils import register_third_party_plugins
register_third_party_plugins()
print(sorted(set(PreTrainedConfig.get_known_choices()) | set(EnvConfig.get_known_choices())))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    for name in ("fetch", "obstacle", "rh_diffusion", "dagger", "mlp"):
        assert f"'{name}'" in out
