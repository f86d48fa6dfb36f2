"""HG-DAgger: the expert takes over beyond a deviation threshold; only takeover frames are labelled, each takeover
is its own dataset episode, and the budget (labels, takeovers) is accounted per round."""

import numpy as np
from dagger_helpers import tiny_run

from lerobot_embodied.dagger.aggregate import read_provenance
from lerobot_embodied.dagger.loop import run_dagger


def test_hg_dagger_labels_only_takeovers(tmp_path):
    cfg = tiny_run(
        tmp_path, rounds=1, beta="constant:0", variant="hg_dagger", hg_threshold=1.0, demo_episodes=2
    )
    records = run_dagger(cfg)
    r0, r1 = records
    assert r0["variant"] == "expert_demos" and r1["variant"] == "hg_dagger"
    prov = read_provenance(tmp_path / "dataset")
    m = prov["round"] == 1
    assert prov["intervention"][m].all()  # every aggregated round-1 frame is a takeover frame
    assert r1["expert_labels"] == r1["expert_executed"] == int(m.sum())
    assert r1["expert_labels"] < 2 * 50  # the learner drove some of the 100 steps unlabelled
    n_segments = len(np.unique(prov["episode_index"][m]))
    # One dataset episode per takeover of >= 2 frames (single-frame takeovers are counted but not aggregated).
    assert 1 <= n_segments <= r1["takeovers"]
    ep_lengths = np.unique(prov["episode_index"][m], return_counts=True)[1]
    assert (ep_lengths >= 2).all()
    assert r1["expert_labels_total"] == 100 + r1["expert_labels"]
    # Spent labels (issue 18 item 7): every takeover frame was queried; a one-frame takeover is discarded from the
    # dataset but its label was spent, so spent - stored is exactly the number of discarded (one-frame) takeovers.
    assert r0["expert_labels_spent"] == r0["expert_labels"] == 100
    assert r1["expert_labels_spent"] - r1["expert_labels"] == r1["takeovers"] - n_segments
    assert r1["expert_labels_spent_total"] == 100 + r1["expert_labels_spent"]
