"""Dependencies point one way (issue 17): the front door `lerobot_embodied` on top; the plugins (`policies/`, `envs/`)
and the statistics (`eval/`) never import it, and `eval/` imports neither torch nor lerobot. Read from the source
(every import statement, lazy ones inside functions included), so a cycle cannot hide behind a late import."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BELOW = sorted(p for d in ("policies", "envs", "eval") for p in (ROOT / d).glob("*/lerobot_*/**/*.py"))
BELOW = sorted({*BELOW, *(ROOT / "eval" / "lerobot_embodied_eval").rglob("*.py")})


def imported_tops(path: Path) -> set[str]:
    """The top-level package of every module an import statement in ``path`` names (relative imports left out)."""
    tops = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            tops |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            tops.add(node.module.split(".")[0])
    return tops


def test_the_walk_sees_every_member():
    members = {p.relative_to(ROOT).parts[0] for p in BELOW}
    assert members == {"policies", "envs", "eval"} and len(BELOW) > 30


@pytest.mark.parametrize("path", BELOW, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_plugin_or_statistics_module_imports_the_front_door(path):
    assert "lerobot_embodied" not in imported_tops(path), f"{path.relative_to(ROOT)} imports lerobot_embodied"


def test_statistics_import_neither_torch_nor_lerobot():
    for path in (ROOT / "eval" / "lerobot_embodied_eval").glob("*.py"):
        bad = imported_tops(path) & {"torch", "lerobot", "gymnasium", "lerobot_embodied"}
        assert not bad, f"{path.relative_to(ROOT)} imports {sorted(bad)}"


def test_imported_tops_reads_lazy_imports(tmp_path):
    f = tmp_path / "m.py"
    f.write_text(
        "import os\n\ndef g():\n    from lerobot_embodied.args import CliError\n    from . import x\n"
    )
    assert imported_tops(f) == {"os", "lerobot_embodied"}


def test_the_shell_spells_the_same_run_environment():
    """The Makefile's RUN_ENV and examples/demo.sh set what lerobot_embodied.runenv.RUN_ENV says, nothing else."""
    import re

    from lerobot_embodied.runenv import RUN_ENV

    make = (ROOT / "Makefile").read_text()
    block = re.search(r"^RUN_ENV := (.*)$", make, re.M).group(1)
    assert dict(kv.split("=", 1) for kv in block.split()) == RUN_ENV
    demo = (ROOT / "examples" / "demo.sh").read_text()
    for key, value in RUN_ENV.items():
        assert f"{key}=${{{key}:-{value}}}" in demo, f"examples/demo.sh does not default {key} to {value}"
