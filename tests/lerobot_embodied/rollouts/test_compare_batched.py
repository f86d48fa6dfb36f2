"""``lerobot compare batch_size=N``: both arms over N-env vector envs give the serial run's records, bit for bit.

Two tiny untrained rh_diffusion checkpoints (stochastic: every plan draws noise), one of them inside the suite's
``dagger`` wrapper (as the demo compares them), on FetchPush with short episodes;
the same comparison runs with ``batch_size=1`` (one episode at a time, LeRobot's rollout on a 1-env vector env)
and ``batch_size=3`` (5 blocks: a batch of 3 and a partial batch of 2 per arm). ``episodes.jsonl`` must be the same
lines in the same order: seeds, arms, the randomized order per block, success, return, length and the SHA-1 of
the executed actions.
"""

import lerobot  # noqa: F401
from rollout_helpers import SEQUENTIAL_COMPARE_ARGS, save_tiny_rh_diffusion

from lerobot_embodied.compare import parse_args, run_compare


def test_batched_compare_gives_the_serial_records(tmp_path):
    from lerobot.envs.configs import EnvConfig

    from lerobot_embodied.plugins import register_plugins

    register_plugins()
    env_cfg = EnvConfig.get_choice_class("fetch")(task="FetchPush-v4", episode_length=12)
    from lerobot_policy_dagger import DaggerConfig
    from lerobot_policy_rh_diffusion import RhDiffusionConfig
    from tiny import TINY_RH_DIFFUSION, save_untrained

    learner = RhDiffusionConfig(
        **{**TINY_RH_DIFFUSION, "num_inference_steps": 3}, device="cpu", push_to_hub=False
    )
    a = str(
        save_untrained(
            DaggerConfig(learner=learner, device="cpu"), env_cfg, tmp_path / "a" / "pretrained_model"
        )
    )
    b = save_tiny_rh_diffusion(tmp_path / "b" / "pretrained_model", env_cfg, num_inference_steps=2)
    logs, lines = [], {}
    for n in (1, 3):
        out = tmp_path / f"cmp_{n}"
        args = parse_args([f"policy_a={a}", f"policy_b={b}", "env=fetch", "env.task=FetchPush-v4",
                           "env.episode_length=12", "trials=5", f"out={out}", "device=cpu", f"batch_size={n}"])  # fmt: skip
        run_compare(args, log=logs.append)
        lines[n] = (out / "episodes.jsonl").read_text().splitlines()
    assert any(m == "batched episodes: 3 envs at a time" for m in logs), logs
    assert len(lines[1]) == 10
    assert lines[3] == lines[1]
    import json

    recs = [json.loads(x) for x in lines[1]]
    assert (
        len({r["actions_sha1"] for r in recs}) == 10
    )  # every episode acted differently: the check has teeth
    assert [r["order"] for r in recs] == list(range(10))


def test_batched_sequential_stop_writes_the_serial_file(tmp_path, monkeypatch):
    """A sequential stop inside a batch: the batch's episodes after the stop are dropped, so episodes.jsonl, the
    decision and the report are the serial run's (LeRobot faked: outcomes a fixed function of seed and arm)."""
    import numpy as np

    from lerobot_embodied import compare
    from lerobot_embodied.rollouts import episodes

    rates = {"ckptA": 0.9, "ckptB": 0.3}

    def outcome(spec, seed):
        u = np.random.default_rng([seed, len(spec), ord(spec[-1])]).random()
        return {"success": bool(u < rates[spec]), "return": float(u), "length": 50}

    class FakeEnv:
        def __init__(self, n=1):
            self.num_envs = n

        def close(self):
            pass

    batches = []
    monkeypatch.setattr(compare, "_make_env", lambda args: (None, FakeEnv()))
    monkeypatch.setattr(compare, "_load_policy", lambda spec, env_cfg, device: {"spec": spec})
    monkeypatch.setattr(compare, "_can_batch", lambda bundle: True)
    # the obstacle env's floor is not this test's
    monkeypatch.setattr(compare, "_add_floor", lambda *args, **kwargs: None)
    monkeypatch.setattr("lerobot_embodied.floors.floor_in_background", lambda env, seeds: lambda: None)
    monkeypatch.setattr(compare, "run_episode", lambda env, bundle, seed: outcome(bundle["spec"], seed))
    monkeypatch.setattr(episodes, "make_rollout_env", lambda cfg, n_envs=1: FakeEnv(n_envs))

    def fake_batch(env, bundle, seeds):
        assert env.num_envs == len(seeds)
        batches.append(len(seeds))
        return [outcome(bundle["spec"], s) for s in seeds]

    monkeypatch.setattr(episodes, "run_episodes", fake_batch)
    base = SEQUENTIAL_COMPARE_ARGS
    results = {}
    for n in (1, 7):
        out = tmp_path / f"b{n}"
        an, test, _ = run_compare(parse_args([*base, f"out={out}", f"batch_size={n}"]), log=lambda *_: None)
        results[n] = (test.to_dict(), an.comparisons, (out / "episodes.jsonl").read_text())
    assert batches and max(batches) == 7  # the batched path ran
    serial_test = results[1][0]
    assert serial_test["n_pairs"] < 60 and serial_test["n_pairs"] % 7 != 0  # stopped inside a batch
    assert results[7] == results[1]
