"""``lerobot dagger`` argument handling (parsing only; the end-to-end runs are in the loop and resume tests)."""

import pytest
from dagger_helpers import TINY_LEARNER_TOKENS
from lerobot_policy_dagger import DaggerConfig

from lerobot_embodied.args import CliError
from lerobot_embodied.commands.dagger import dagger_config, main


def test_learner_tokens_imply_the_dagger_wrapper():
    cfg = dagger_config(
        [
            "env=fetch",
            "env.task=FetchReach-v4",
            *TINY_LEARNER_TOKENS,
            "rounds=4",
            "beta=exp:0.7",
            "resume=true",
        ]
    )
    assert isinstance(cfg.policy, DaggerConfig)
    assert cfg.policy.learner.type == "rh_diffusion" and cfg.policy.learner.down_dims == (32, 64)
    assert cfg.env.type == "fetch" and cfg.env.task == "FetchReach-v4"
    assert (cfg.rounds, cfg.beta, cfg.resume) == (4, "exp:0.7", True)


def test_bare_policy_is_allowed():
    cfg = dagger_config(["env=fetch", "policy=rh_diffusion", "beta=0.9,0.5", "rounds=2"])
    assert cfg.policy.type == "rh_diffusion" and cfg.beta == "0.9,0.5"


@pytest.mark.parametrize(
    ("tokens", "match"),
    [
        (["policy.learner.type=rh_diffusion"], "env=<type>"),
        (["env=fetch"], "policy.learner.type=<type>"),
        (["env=fetch", "policy=dagger"], "needs policy.learner.type"),
        (["env=fetch", "policy.learner.type=nope"], "Unknown policy type 'nope'"),
        (["env=fetch", "env.task=FetchSlide-v9", "policy.learner.type=act"], "Valid tasks"),
        (["env=fetch", "rounds"], "Malformed argument"),
    ],
)
def test_usage_errors_say_what_to_write(tokens, match):
    with pytest.raises(CliError, match=match):
        dagger_config(tokens)


def test_main_reports_errors_with_exit_codes(tmp_path, capsys):
    assert main(["env=fetch", "policy.learner.type=rh_diffusion", "beta=exp:3", f"out={tmp_path}"]) == 2
    assert "every beta must be in [0, 1]" in capsys.readouterr().err
    assert main(["--help"]) == 0
