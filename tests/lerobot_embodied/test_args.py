"""The front door's key=value translation (pure, no LeRobot import) and its one parser (parse_config)."""

import dataclasses

import pytest

from lerobot_embodied.args import CliError, flag_value, has_flag, parse_config, split_own, translate_args
from lerobot_embodied.commands.eval import eval_flags
from lerobot_embodied.commands.train import train_flags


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


# -- the one parser of the suite's own commands ------------------------------------------------------------------
@dataclasses.dataclass
class _Inner:
    root: str | None = None


@dataclasses.dataclass
class _Options:
    # A flag.
    flag: bool = False
    xs: tuple[int, ...] = (1,)
    n: int | None = None
    name: str = "x"
    inner: _Inner = dataclasses.field(default_factory=_Inner)

    def __post_init__(self) -> None:
        if self.n is not None and self.n < 0:
            raise CliError(f"n must be >= 0, got {self.n}.")


def test_parse_config_spells_values_like_lerobot():
    cfg = parse_config(
        _Options, ["flag=on", "xs=[2,3]", "n=null", "name=1:30", "--inner.root=it's"], command="t"
    )
    assert cfg == _Options(flag=True, xs=(2, 3), n=None, name="1:30", inner=_Inner(root="it's"))
    assert parse_config(_Options, ["name=on"], command="t").name == "on"  # a string stays as written


@pytest.mark.parametrize(
    ("tokens", "needle"),
    [
        (["flag=1"], "flag='1': Couldn't parse '1' into a bool; write booleans true/false"),
        (["xs=1,2"], "xs='1,2'"),
        (["bogus=3"], "unknown option 'bogus' for `lerobot t`; its options are flag, inner, n, name, xs"),
        (["n=-1"], "n must be >= 0, got -1."),  # the config's own check, not draccus's wrapper
        (["justaword"], "Malformed argument 'justaword'"),
    ],
)
def test_parse_config_errors_name_the_key_value_and_fix(tokens, needle):
    with pytest.raises(CliError) as e:
        parse_config(_Options, tokens, command="t")
    assert needle in str(e.value) and "\n" not in str(e.value)


def test_help_lists_every_key_with_its_default(capsys):
    with pytest.raises(SystemExit) as e:
        parse_config(_Options, ["--help"], command="t")
    assert e.value.code == 0
    out = capsys.readouterr().out
    for line in ("flag=false  A flag.", "xs=[1]", "n=null", "name=x", "inner.root=null"):
        assert line in out


def test_split_own_takes_the_front_doors_keys_and_leaves_the_rest():
    own, rest = split_own(
        _Options, ["policy=mlp", "flag=true", "in.x=1", "n=2"], command="t", aliases={"in.x": "n"}
    )
    assert rest == ["policy=mlp"] and own.flag and own.n == 2
