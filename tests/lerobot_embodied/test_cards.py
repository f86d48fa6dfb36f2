"""lerobot_embodied.cards directly (issue 17 item 6): the model card of a pushed policy, written offline."""

import json

import pytest
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_STATE
from lerobot_embodied_eval.intervals import proportion_ci
from lerobot_policy_mlp import MlpConfig

from lerobot_embodied.cards import policy_card


@pytest.fixture
def model_dir(tmp_path):
    cfg = MlpConfig(input_features={OBS_STATE: PolicyFeature(FeatureType.STATE, (4,))},
                    output_features={ACTION: PolicyFeature(FeatureType.ACTION, (2,))}, device="cpu",
                    push_to_hub=False)  # fmt: skip
    cfg.save_pretrained(tmp_path)
    (tmp_path / "train_config.json").write_text(json.dumps(
        {"steps": 3000, "batch_size": 64, "seed": 0, "optimizer": {"type": "adamw", "lr": 0.001},
         "dataset": {"repo_id": "local/fetch_push", "root": str(tmp_path / "no_such_dataset")}}))  # fmt: skip
    return tmp_path


def test_card_has_lerobot_fields_training_settings_and_the_type(model_dir):
    text = policy_card(model_dir, "my-org/fetch_push_mlp")
    assert text.startswith("---") and "library_name: lerobot" in text and "pipeline_tag: robotics" in text
    assert "- mlp" in text and "- lerobot-embodied" in text
    assert "my-org/fetch_push_mlp" in text and "3000" in text
    assert "95% Wilson" not in text  # no eval_info given: no interval table


def test_card_evaluation_rows_are_the_intervals_of_the_counts(model_dir):
    info = {"per_task": [{"task_group": "fetch", "metrics": {"successes": [True] * 7 + [False] * 3}},
                         {"task_group": "empty", "metrics": {"successes": []}}]}  # fmt: skip
    text = policy_card(model_dir, "my-org/x", eval_info=info)
    w, cp = proportion_ci(7, 10, method="wilson"), proportion_ci(7, 10, method="clopper_pearson")
    row = f"| fetch | 7/10 | 0.700 | [{w.low:.3f}, {w.high:.3f}] | [{cp.low:.3f}, {cp.high:.3f}] |"
    assert row in text
    assert "| empty |" not in text  # a task with no episodes gets no row
