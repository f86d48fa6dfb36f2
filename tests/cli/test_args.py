"""The front door's key=value translation (pure, no LeRobot import)."""

import pytest

from lerobot_embodied.args import CliError, flag_value, has_flag, translate_args
from lerobot_embodied.cli import eval_flags, train_flags


def test_design_card_example_translates_to_lerobot_train_flags():
    tokens = ["policy=act", "env=fetch", "dataset.repo_id=local/fetch_push", "dataset.root=/d", "steps=200"]
    assert translate_args(tokens) == [
        "--policy.type=act",
        "--env.type=fetch",
        "--dataset.repo_id=local/fetch_push",
        "--dataset.root=/d",
        "--steps=200",
    ]


def test_native_flags_pass_through_unchanged_including_separate_values():
    tokens = ["--policy.type=act", "--steps", "5", "batch_size=2", "--help"]
    assert translate_args(tokens) == ["--policy.type=act", "--steps", "5", "--batch_size=2", "--help"]


def test_values_keep_their_equals_signs_and_brackets():
    assert translate_args(["env.randomize.friction=[0.5,1.5]", "job_name=a=b"]) == [
        "--env.randomize.friction=[0.5,1.5]",
        "--job_name=a=b",
    ]


@pytest.mark.parametrize("bad", ["steps", "=3", "1x=2", "a..b=3", "a.=3"])
def test_malformed_tokens_say_what_was_expected(bad):
    with pytest.raises(CliError, match=r"expected key=value|Malformed key"):
        translate_args([bad])


def test_empty_choice_value_is_an_error():
    with pytest.raises(CliError, match="needs a type name"):
        translate_args(["policy="])


def test_flag_helpers():
    flags = ["--policy.type=act", "--env.task", "FetchPush-v4"]
    assert flag_value(flags, "policy.type") == "act"
    assert flag_value(flags, "env.task") == "FetchPush-v4"
    assert flag_value(flags, "env.type") is None
    assert has_flag(flags, "env.task") and not has_flag(flags, "env")


def test_train_adds_offline_defaults_unless_given():
    flags = train_flags(["policy=act"])
    assert "--policy.push_to_hub=false" in flags and "--wandb.enable=false" in flags
    flags = train_flags(["policy=act", "policy.push_to_hub=true", "wandb.enable=true"])
    assert flags.count("--policy.push_to_hub=true") == 1 and "--policy.push_to_hub=false" not in flags
    assert "--wandb.enable=false" not in flags


def test_eval_defaults_to_sync_envs_unless_given():
    assert "--eval.use_async_envs=false" in eval_flags(["env=fetch"])
    assert eval_flags(["env=fetch", "eval.use_async_envs=true"]).count("--eval.use_async_envs=true") == 1
