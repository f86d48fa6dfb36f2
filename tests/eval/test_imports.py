"""The statistics package imports without torch or lerobot: every module of it, the stats CLI included."""

import subprocess
import sys

CODE = """
import importlib, pkgutil, sys
import lerobot_embodied_eval
for m in pkgutil.iter_modules(lerobot_embodied_eval.__path__):
    importlib.import_module(f"lerobot_embodied_eval.{m.name}")
heavy = sorted(m for m in sys.modules if m.split('.')[0] in ('torch', 'lerobot', 'gymnasium', 'lerobot_embodied'))
print(heavy)
sys.exit(1 if heavy else 0)
"""


def test_core_imports_without_torch_or_lerobot():
    out = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
