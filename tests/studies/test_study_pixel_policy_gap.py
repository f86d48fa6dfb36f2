"""studies/pixel_policy_gap.py's pure pieces: the ridge readout and the variant table (the study itself trains)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import torch

STUDY = Path(__file__).resolve().parents[2] / "studies" / "pixel_policy_gap.py"


def _study():
    spec = importlib.util.spec_from_file_location("pixel_policy_gap", STUDY)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_ridge_readout_recovers_a_linear_map_and_reports_per_column_error():
    study = _study()
    g = torch.Generator().manual_seed(0)
    w = torch.randn(6, 3, generator=g, dtype=torch.float64)
    x_tr, x_te = (
        torch.randn(400, 6, generator=g, dtype=torch.float64),
        torch.randn(100, 6, generator=g, dtype=torch.float64),
    )
    mae = study.ridge_mae(x_tr, x_tr @ w + 2.0, x_te, x_te @ w + 2.0)
    assert len(mae) == 3 and max(mae) < 0.05  # exact map, small penalty: near-zero error per output
    noise = study.ridge_mae(x_tr, torch.randn(400, 3, generator=g, dtype=torch.float64), x_te,
                            torch.randn(100, 3, generator=g, dtype=torch.float64))  # fmt: skip
    assert min(noise) > 0.5  # unrelated targets: about E|N(0, 1)| = 0.8


def test_every_variant_is_one_change_from_a_policy_default():
    study = _study()
    assert study.VARIANTS["mlp"] == ("mlp", {}) and study.VARIANTS["rh"] == ("rh_diffusion", {})
    from lerobot_policy_mlp import MlpConfig
    from lerobot_policy_rh_diffusion import RhDiffusionConfig

    for kind, overrides in study.VARIANTS.values():
        cls = MlpConfig if kind == "mlp" else RhDiffusionConfig
        cfg = cls(**overrides)  # every override is a field the config accepts
        assert all(getattr(cfg, k) == v for k, v in overrides.items())
