"""``lerobot tokenizer fit | report`` end to end on a tiny LeRobotDataset (tiny RVQ), and its usage errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
from lerobot_policy_tok_vla.tokenizers import load_tokenizer

from lerobot_embodied.commands.tokenizer import main

DS = ["dataset.repo_id=local/tok_test"]
RVQ_TINY = ["levels=3", "codebook_size=16", "latents=2", "latent_dim=4", "hidden=16", "steps=40", "batch_size=32",
            "progress=false"]  # fmt: skip


@pytest.fixture(scope="module")
def fitted_dirs(tiny_dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli")
    root = [f"dataset.root={tiny_dataset}"]
    args = {
        "uniform": ["n_bins=256", "bounds=minmax"],
        "quantile": ["tokenizer.n_bins=64"],
        "rvq": RVQ_TINY,
        "fast": ["scale=10", "vocab_size=256"],
    }
    dirs = {}
    for kind, extra in args.items():
        d = out / kind
        assert main(["fit", *DS, *root, f"tokenizer={kind}", "chunk=8", "holdout=2", f"out={d}", *extra]) == 0
        dirs[kind] = d
    return dirs


def test_fit_saves_tokenizer_with_provenance(fitted_dirs):
    tok = load_tokenizer(fitted_dirs["rvq"])
    assert tok.kind == "rvq" and tok.levels == 3 and tok.horizon == 8 and tok.action_dim == 4
    assert tok.meta["heldout_episodes"] == [4, 5] and tok.meta["fit_episodes"] == [0, 1, 2, 3]
    assert tok.meta["dataset"]["repo_id"] == "local/tok_test"
    assert load_tokenizer(fitted_dirs["quantile"]).n_bins == 64


def test_report_side_by_side(fitted_dirs, tiny_dataset, tmp_path, capsys):
    dirs = [str(fitted_dirs[k]) for k in ("uniform", "quantile", "rvq", "fast")]
    rc = main(
        ["report", *dirs, *DS, f"dataset.root={tiny_dataset}", "heldout=true", f"out={tmp_path}", "repeats=1"]
    )
    assert rc == 0
    doc = json.loads((tmp_path / "report.json").read_text())
    toks = doc["tokenizers"]
    assert [t["name"] for t in toks] == ["uniform", "quantile", "rvq", "fast"]
    for t in toks:
        assert {"name", "kind", "tokens_per_chunk", "mean_abs_error", "max_abs_error"} <= set(t)
        assert len(t["mean_abs_error"]) == 4 and len(t["max_abs_error"]) == 4
        assert {
            "gripper_sign_flips",
            "out_of_range_rate",
            "usage",
            "encode_values_per_s",
            "decode_values_per_s",
        } <= set(t)
        assert t["n_chunks"] == 2 * (40 - 8 + 1)  # the two held-out episodes only
    assert toks[0]["tokens_per_chunk"] == 32 and toks[2]["tokens_per_chunk"] == 6
    assert toks[0]["max_abs_error"][3] <= 2 / 256 / 2 + 1e-6  # the +-1 gripper: 256 bins over [-1, 1]
    assert toks[0]["gripper_sign_flips"] == 0
    assert len(toks[2]["levels"]) == 3
    assert toks[3]["repairs"] == 0
    assert (tmp_path / "report.md").read_text().startswith("# Action tokenizer report")
    assert (tmp_path / "error_vs_tokens.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_front_door_reaches_the_cli(fitted_dirs, tiny_dataset, tmp_path):
    from lerobot_embodied.cli import main as lerobot_main

    rc = lerobot_main(["tokenizer", "report", str(fitted_dirs["uniform"]), *DS, f"dataset.root={tiny_dataset}",
                       "episodes=0:2", f"out={tmp_path}", "repeats=1"])  # fmt: skip
    assert rc == 0 and json.loads((tmp_path / "report.json").read_text())["tokenizers"][0]["n_chunks"] == 66


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["fit", "tokenizer=uniform", "out=X"], "dataset.repo_id"),
        (["fit", *DS, "tokenizer=bins", "out=X"], "Unknown tokenizer='bins'"),
        (["fit", *DS, "tokenizer=uniform", "out=X", "n_bin=3"], "unknown option 'n_bin'"),
        (["fit", *DS, "tokenizer=uniform", "out=X", "n_bins=many"], "n_bins='many': Couldn't parse"),
        (["fit", *DS, "tokenizer=rvq", "out=X", "quantizer_dropout=maybe"], "write booleans true/false"),
        (["fit", *DS, "tokenizer=uniform", "out=X", "chunk=41"], "longer than every episode"),
        (["report", *DS, "out=X"], "TOKENIZER_DIR"),
        (["shrink"], "unknown subcommand"),
    ],
)
def test_usage_errors_exit_2_and_say_what_to_fix(args, message, tiny_dataset, tmp_path, capsys):
    args = [a.replace("out=X", f"out={tmp_path / 'o'}") for a in args]
    if args[0] == "fit" and any(a.startswith("dataset.repo_id") for a in args):
        args.append(f"dataset.root={tiny_dataset}")
    assert main(args) == 2
    assert message in capsys.readouterr().err


def test_fit_on_dataset_without_action_names_the_column(no_action_dataset, tmp_path, capsys):
    rc = main(
        ["fit", *DS, f"dataset.root={no_action_dataset}", "tokenizer=uniform", "chunk=4", f"out={tmp_path}"]
    )
    assert rc == 2 and "no 'action' column" in capsys.readouterr().err
    assert main(["--help"]) == 0 and "lerobot tokenizer fit" in capsys.readouterr().out
    assert main(["fit", "tokenizer=rvq", "--help"]) == 0
    out = capsys.readouterr().out
    assert "dataset.repo_id=null" in out and "chunk=16" in out and "quantizer_dropout=true" in out


def test_report_decodes_what_fit_saw(fitted_dirs, tiny_dataset):
    from lerobot_policy_tok_vla.tokenizers.data import load_action_chunks

    tok = load_tokenizer(fitted_dirs["uniform"])
    x = load_action_chunks("local/tok_test", str(tiny_dataset), chunk=8, episodes=[0]).chunks
    assert np.abs(tok.decode(tok.encode(x)) - x).max() <= tok.bin_width.max() / 2 + 1e-6
