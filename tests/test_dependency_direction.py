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


def _module_graph(roots: list[Path]) -> dict[str, set[str]]:
    """Module -> the modules of the same tree its import statements name (lazy ones included), by dotted name."""
    mods: dict[str, Path] = {}
    for root in roots:
        for p in root.rglob("*.py"):
            parts = p.relative_to(root.parent).with_suffix("").parts
            mods[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = p
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for m, p in mods.items():
        base = m if p.name == "__init__.py" else m.rpartition(".")[0]
        for node in ast.walk(ast.parse(p.read_text(), filename=str(p))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                parts = base.split(".")[: len(base.split(".")) - node.level + 1] if node.level else []
                mod = ".".join([*parts, *([node.module] if node.module else [])])
                targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in mods else mod for a in node.names]
            else:
                continue
            for t in targets:
                while t and t not in mods:
                    t = t.rpartition(".")[0]
                if t and t != m:
                    graph[m].add(t)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_import_circle_in_any_package():
    """No module reaches itself through imports (lazy ones too): each package's rooms import one way."""
    plugins = sorted(
        p.parent for d in ("policies", "envs") for p in (ROOT / d).glob("*/lerobot_*/__init__.py")
    )
    roots = [ROOT / "lerobot_embodied", *plugins, ROOT / "eval" / "lerobot_embodied_eval"]
    graph = _module_graph(roots)
    assert len(graph) > 60
    assert _cycles(graph) == []


def test_the_circle_check_sees_a_lazy_circle(tmp_path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from . import b\n")
    (pkg / "b.py").write_text("def f():\n    from pkg.a import x\n")
    (pkg / "c.py").write_text("from .a import b\n")
    assert _cycles(_module_graph([pkg])) == [["pkg.a", "pkg.b"]]


def test_commands_are_the_only_modules_with_a_main():
    """A command is ``lerobot_embodied/commands/<cmd>.py`` (dispatched by ``cli.py``); library modules hold no
    ``main``, so a newcomer tells a command from a library by where it lives."""
    pkg = ROOT / "lerobot_embodied"
    with_main = sorted(
        str(p.relative_to(pkg))
        for p in pkg.rglob("*.py")
        if any(
            isinstance(n, ast.FunctionDef) and n.name.endswith("main") for n in ast.parse(p.read_text()).body
        )
    )
    assert with_main and all(m.startswith("commands/") or m == "cli.py" for m in with_main), with_main


def test_no_library_module_imports_a_command():
    """Commands sit on top of the libraries: nothing outside ``commands/`` and ``cli.py`` imports either."""
    graph = _module_graph([ROOT / "lerobot_embodied"])
    up = {m for m in graph if m.startswith("lerobot_embodied.commands") or m == "lerobot_embodied.cli"}
    wrong = {m: sorted(graph[m] & up) for m in graph if m not in up and graph[m] & up}
    assert not wrong, wrong
