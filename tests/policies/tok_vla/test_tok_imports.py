"""The package stays light: LeRobot's plugin discovery imports it in every lerobot-train run."""

from __future__ import annotations

import subprocess
import sys

CODE = (
    "import sys, lerobot_policy_tok_vla, lerobot_policy_tok_vla.tokenizers as t; "
    "print(sorted(m for m in ('torch', 'scipy', 'tokenizers', 'vector_quantize_pytorch', 'lerobot') if m in sys.modules))"
)


def test_package_and_binning_tokenizers_do_not_import_torch():
    out = subprocess.run(
        [sys.executable, "-c", CODE], capture_output=True, text=True, check=True, timeout=120
    )
    assert out.stdout.strip() == "[]"


def test_lazy_classes_resolve():
    from lerobot_policy_tok_vla import tokenizers

    assert tokenizers.FASTTokenizer.kind == "fast" and tokenizers.RVQTokenizer.kind == "rvq"
