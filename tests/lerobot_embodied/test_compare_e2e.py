"""`lerobot compare` for real: two tiny ACT checkpoints (LeRobot's own save format) on the suite's `fetch` env."""

import json

import lerobot  # noqa: F401
import pytest


def _tiny_act_checkpoint(path, seed):
    """A randomly initialised 16-wide ACT saved like lerobot-train's `pretrained_model` dir."""
    import torch
    from lerobot.configs.types import FeatureType, PolicyFeature
    from lerobot.policies.act.configuration_act import ACTConfig
    from lerobot.policies.act.modeling_act import ACTPolicy
    from lerobot.policies.factory import make_pre_post_processors

    torch.manual_seed(seed)
    cfg = ACTConfig(
        input_features={
            "observation.state": PolicyFeature(FeatureType.STATE, (10,)),
            "observation.environment_state": PolicyFeature(FeatureType.ENV, (15,)),
        },
        output_features={"action": PolicyFeature(FeatureType.ACTION, (4,))},
        dim_model=16, n_heads=2, dim_feedforward=32, n_encoder_layers=1, n_decoder_layers=1,
        chunk_size=4, n_action_steps=4, use_vae=False, device="cpu", push_to_hub=False,
    )  # fmt: skip
    stats = {
        "observation.state": {"mean": torch.zeros(10), "std": torch.ones(10)},
        "observation.environment_state": {"mean": torch.zeros(15), "std": torch.ones(15)},
        "action": {"mean": torch.zeros(4), "std": torch.ones(4)},
    }
    pre, post = make_pre_post_processors(cfg, dataset_stats=stats)
    ACTPolicy(cfg).save_pretrained(path)
    pre.save_pretrained(path)
    post.save_pretrained(path)
    return str(path)


@pytest.mark.slow
def test_compare_on_fetch_with_two_checkpoints(tmp_path, capsys):
    import lerobot_env_embodied  # noqa: F401  (a broken install fails, it does not skip)

    from lerobot_embodied.commands.compare import compare_main
    from lerobot_embodied.durable import read_log

    a = _tiny_act_checkpoint(tmp_path / "a" / "pretrained_model", 0)
    b = _tiny_act_checkpoint(tmp_path / "b" / "pretrained_model", 1)
    out = tmp_path / "cmp"
    argv = [f"policy_a={a}", f"policy_b={b}", "env=fetch", "env.task=FetchPush-v4", "env.episode_length=20",
            "trials=2", "sequential=true", f"out={out}", "device=cpu"]  # fmt: skip
    assert compare_main(argv) == 0
    recs = read_log(out / "episodes.jsonl")
    assert len(recs) == 4 and {r["seed"] for r in recs} == {1000, 1001}
    assert all(r["length"] == 20 for r in recs)  # the env's TimeLimit (no success by random weights)
    rep = json.loads((out / "report.json").read_text())
    assert rep["comparisons"][0]["design"] == "paired"
    assert rep["sequential"]["test"]["n_pairs"] == 2
    for name in ("report.md", "forest.png", "difference.png", "sequential.png"):
        assert (out / name).stat().st_size > 0
    # Resume: nothing left to run, same report.
    assert compare_main(argv) == 0
    assert len(read_log(out / "episodes.jsonl")) == 4
    assert "report:" in capsys.readouterr().out


@pytest.mark.slow
def test_compare_unknown_env_and_missing_checkpoint(tmp_path, capsys):
    from lerobot_embodied.commands.compare import compare_main

    assert compare_main(["policy_a=x", "policy_b=y", "env=nope", f"out={tmp_path / 'o'}", "trials=1"]) == 2
    assert "Unknown env type 'nope'" in capsys.readouterr().err
    argv = [
        "policy_a=/nonexistent/a",
        "policy_b=/nonexistent/b",
        "env=fetch",
        f"out={tmp_path / 'p'}",
        "trials=1",
    ]
    assert compare_main(argv) == 2
    assert "Cannot load policy" in capsys.readouterr().err
