"""Bad input fails with a ValueError that names the problem and the fix."""

from __future__ import annotations

import numpy as np
import pytest
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_IMAGE, OBS_STATE
from lerobot_policy_tok_vla.backbone_tok_vla import build_tiny_backbone
from lerobot_policy_tok_vla.modeling_tok_vla import TokVLAPolicy
from lerobot_policy_tok_vla.tokenizers import make_tokenizer
from tok_vla_helpers import ACTION_DIM, batch, tiny_config


def test_no_camera_and_no_state_read_is_refused():
    cfg = tiny_config(input_features={OBS_STATE: PolicyFeature(FeatureType.STATE, (4,))}, state_mode="none")
    with pytest.raises(ValueError, match=r"needs a camera image.*or a state feature.*state_mode"):
        TokVLAPolicy(cfg)


def test_state_wider_than_max_state_dim_is_refused():
    with pytest.raises(
        ValueError, match=r"observation.state. has 4 dims but max_state_dim=3.*max_state_dim=4"
    ):
        TokVLAPolicy(tiny_config(max_state_dim=3))


def test_batch_without_the_image_is_refused():
    policy = TokVLAPolicy(tiny_config()).eval()
    b = batch(2, with_action=False)
    del b[OBS_IMAGE]
    with pytest.raises(ValueError, match=r"observation.image.*pixels_agent_pos"):
        policy.select_action(b)


def test_task_longer_than_the_context():
    policy = TokVLAPolicy(tiny_config(tiny_max_length=48)).eval()
    b = batch(2, with_action=False)
    b["task"] = ["reach the goal", "reach " * 40]
    with pytest.raises(ValueError, match=r"exceeds the backbone's context of 48"):
        policy.predict_action_chunk(b)


def test_tokenizer_vocabulary_that_does_not_fit_the_backbone(tmp_path):
    model, processor = build_tiny_backbone(tiny_config(), ["reach the goal"], 257)  # ~300 base ids
    model.save_pretrained(tmp_path / "vlm")
    processor.save_pretrained(tmp_path / "vlm")
    with pytest.raises(ValueError, match=r"does not fit the backbone.*4097 reserved ids"):
        TokVLAPolicy(tiny_config(vlm_path=str(tmp_path / "vlm"), n_bins=4096))
    with pytest.raises(ValueError, match=r"overlap special tokens"):
        TokVLAPolicy(tiny_config(vlm_path=str(tmp_path / "vlm"), action_token_offset=0))


def test_missing_backbone_path():
    with pytest.raises(ValueError, match=r"vlm_path='/nonexistent/model'.*vlm_config=tiny"):
        TokVLAPolicy(tiny_config(vlm_path="/nonexistent/model"))


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"n_action_steps": 9}, r"n_action_steps"),
        ({"action_tokenizer": "bpe"}, r"action_tokenizer"),
        ({"decoding": "beam"}, r"decoding"),
        ({"vlm_config": "huge"}, r"vlm_path"),
        ({"prompt_template": "go"}, r"\{task\}"),
        ({"temperature": -1.0}, r"temperature"),
        ({"lora_rank": -2}, r"lora_rank"),
        ({"tiny_image_size": 30}, r"tiny_patch_size"),
        ({"state_mode": "bins"}, r"state_mode"),
        ({"label_sigma": -1.0}, r"label_sigma"),
        ({"max_state_dim": 0}, r"max_state_dim"),
    ],
)
def test_bad_config_values(overrides, message):
    with pytest.raises(ValueError, match=message):
        tiny_config(**overrides)


def test_data_fitted_tokenizer_without_a_dataset():
    with pytest.raises(ValueError, match=r"no dataset was given.*action_tokenizer_path"):
        TokVLAPolicy(tiny_config(action_tokenizer="rvq"))


def test_tokenizer_of_another_action_dim_or_horizon(tmp_path):
    rng = np.random.default_rng(0)
    wrong_dim = make_tokenizer("uniform").fit(rng.uniform(-1, 1, (10, 4, ACTION_DIM + 1)))
    wrong_dim.save_pretrained(tmp_path / "u")
    with pytest.raises(ValueError, match=r"A=3 action dims"):
        TokVLAPolicy(tiny_config(action_tokenizer_path=str(tmp_path / "u")))
    rvq = make_tokenizer("rvq", levels=1, codebook_size=4, steps=1, batch_size=8, progress=False)
    rvq.fit(rng.uniform(-1, 1, (32, 8, ACTION_DIM)))
    with pytest.raises(ValueError, match=r"H=8 steps but chunk_size=4"):
        TokVLAPolicy(tiny_config(action_tokenizer_path=_save(rvq, tmp_path / "r")))


def _save(tok, path) -> str:
    tok.save_pretrained(path)
    return str(path)


def test_action_of_the_wrong_horizon():
    policy = TokVLAPolicy(tiny_config())
    b = batch(2)
    b[ACTION] = b[ACTION][:, :2]
    with pytest.raises(ValueError, match=r"chunk_size=4"):
        policy.forward(b)
