"""``bench/tok_vla.py``: the variant parser and the ``lerobot train`` flags a ``--success`` variant becomes."""


def test_variants_parse_to_policy_flags(load_bench):
    tok_vla = load_bench("tok_vla")
    variants = tok_vla.parse_variants(
        ["default:", "ce:label_sigma=0,l1_weight=0", "dim:state_mode=dim", "wide:lora_rank=4,dtype=float32"]
    )
    assert variants == {
        "default": {},
        "ce": {"label_sigma": 0, "l1_weight": 0},
        "dim": {"state_mode": "dim"},
        "wide": {"lora_rank": 4, "dtype": "float32"},
    }
    assert tok_vla.variant_flags(variants["ce"]) == ["policy.label_sigma=0", "policy.l1_weight=0"]
    assert tok_vla.variant_flags({"freeze_vision_tower": True, "tiny_extra_words": ["a", "b"]}) == [
        "policy.freeze_vision_tower=true",
        "policy.tiny_extra_words=[a,b]",
    ]
    assert tok_vla.variant_flags({}) == []


def test_latency_mode_takes_named_checkpoints(load_bench):
    import pytest

    tok_vla = load_bench("tok_vla")
    args = tok_vla.latency_args(["--latency", "uniform=/a", "rvq=/b", "--data", "/d"])
    assert args.latency == ["uniform=/a", "rvq=/b"] and args.frames == 40
    with pytest.raises(SystemExit, match="NAME=CHECKPOINT_DIR"):
        tok_vla.main(["--latency", "/just/a/path", "--data", "/d"])
