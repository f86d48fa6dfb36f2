"""`bench/tok_vla_goal_probe.py`: goal readout from FetchReach pixels (a diagnostic of the multi-task tok_vla).

On 8 freshly recorded scripted FetchReach-v4 episodes (32 px camera): the loaded frames have the shapes and labels the
probe relies on (goal constant in an episode, first frames), both tower readouts run and give (B, 3), the probe's
report has its keys, and the small CNN fits the 8 first-frame images (which differ only by the goal) well below the
predict-the-mean error: it fails if the recorded images did not show the goal, or if the training loop did not learn.
The frozen-tower ridge readout runs and recovers a known linear map (and no map from noise).
"""

from __future__ import annotations

import lerobot_env_embodied  # noqa: F401
import pytest


@pytest.mark.timeout(300)
def test_goal_probe_on_recorded_frames(tmp_path, load_bench):
    import torch

    bench = load_bench("tok_vla_goal_probe")
    root = bench.record_task(tmp_path / "reach", bench.TASK, 8, seed=0, size=32)
    data = bench.load_goal_frames(root)
    n = len(data["goal"])
    assert data["image"].shape == (n, 3, 32, 32) and data["image"].dtype == torch.uint8
    assert data["goal"].shape == (n, 3) and data["episode"].shape == data["frame"].shape == (n,)
    for e in torch.unique(data["episode"]):  # the label is the episode's goal
        g = data["goal"][data["episode"] == e]
        assert torch.allclose(g, g[0].expand_as(g))
    idx = bench.split(data, heldout_episodes=2)
    assert len(idx["train_first"]) == 6 and len(idx["heldout_first"]) == 2
    assert len(idx["train_all"]) + len(idx["heldout_all"]) == n
    with pytest.raises(ValueError, match="heldout_episodes"):
        bench.split(data, heldout_episodes=8)

    first = data["frame"] == 0
    img, goal = data["image"][first], data["goal"][first]  # (8, 3, 32, 32), (8, 3)
    assert goal.std(0).min() > 0.01  # distinct goals (metres)
    for kind in ("tower-mean", "tower-flat"):
        model = bench.make_readout(kind, 32, 8, seed=0)
        assert model(img[:2].float() / 255).shape == (2, 3)

    cnn, info = bench.fit(
        bench.make_readout("cnn", 32, 8, seed=0), img, goal, steps=150, batch_size=8, lr=1e-3, seed=0
    )
    fit_err = bench.scores(bench.predict(cnn, img), goal)["mae_cm"]
    mean_err = bench.scores(goal.mean(0).expand_as(goal), goal)["mae_cm"]
    assert info["loss_last100"] < info["loss_first20"], info
    assert all(f < 0.5 * m for f, m in zip(fit_err, mean_err, strict=True)), (fit_err, mean_err)

    report = bench.probe(
        data, 32, 8, heldout_episodes=2, steps=3, batch_size=4, seeds=(0,), log=lambda *_: None
    )
    assert set(report) == {"settings", "counts", "goal_std_cm", "rows"}
    assert [(r["readout"], r["train_set"]) for r in report["rows"]] == [
        (k, t) for k in bench.READOUTS for t in ("first", "all")
    ]
    for r in report["rows"]:
        for split in ("train", "heldout_first", "heldout_all"):
            assert len(r[split]["mae_cm"]) == len(r[split]["r2"]) == 3
    assert "| 32 px (16 tokens) | cnn | all |" in bench.table([report])

    init = {"init": bench.make_readout("tower-mean", 32, 8, seed=0).eval()}
    rows = bench.frozen_probe(data, init, heldout_episodes=2, log=lambda *_: None)
    assert [(r["readout"], r["train_set"]) for r in rows] == [
        (f"init-{p} (frozen, ridge)", t) for p in ("mean", "flat") for t in ("first", "all")
    ]


def test_ridge_recovers_a_linear_map(load_bench):
    import torch

    bench = load_bench("tok_vla_goal_probe")
    g = torch.Generator().manual_seed(0)
    x = torch.randn(200, 5, generator=g)  # (N, D)
    y = x @ torch.randn(5, 3, generator=g) + 0.01 * torch.randn(200, 3, generator=g)  # (N, 3)
    pred, alpha = bench.ridge_fit_predict(x[:150], y[:150], torch.arange(150))
    assert min(bench.scores(pred(x[150:]), y[150:])["r2"]) > 0.99 and alpha <= 1
    noise = torch.randn(200, 3, generator=g)  # unrelated to x: CV shrinks hard, no held-out skill
    pred, alpha = bench.ridge_fit_predict(x[:150], noise[:150], torch.arange(150))
    assert alpha >= 100 and max(bench.scores(pred(x[150:]), noise[150:])["r2"]) < 0.05


def test_insert_subsection(load_bench):
    bench = load_bench("tok_vla_goal_probe")
    text = f"# R\n\n{bench.MT_SECTION}\n\nbody\n\n## next\n\nx\n"
    sub = f"{bench.SUBSECTION}\n\nv1\n"
    once = bench.insert_subsection(text, sub)
    assert once == f"# R\n\n{bench.MT_SECTION}\n\nbody\n\n{sub}\n## next\n\nx\n"
    twice = bench.insert_subsection(once, f"{bench.SUBSECTION}\n\nv2\n")
    assert "v1" not in twice and twice.count(bench.SUBSECTION) == 1 and twice.endswith("## next\n\nx\n")
    with pytest.raises(ValueError, match="multi-task"):
        bench.insert_subsection("# R\n", sub)
