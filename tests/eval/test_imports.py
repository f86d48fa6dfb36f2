"""The statistics core and the stats CLI must import without torch or lerobot."""

import subprocess
import sys

CODE = """
import sys
import lerobot_embodied_eval, lerobot_embodied_eval.cli, lerobot_embodied_eval.report, lerobot_embodied_eval.compare
heavy = sorted(m for m in sys.modules if m.split('.')[0] in ('torch', 'lerobot', 'gymnasium'))
print(heavy)
sys.exit(1 if heavy else 0)
"""


def test_core_imports_without_torch_or_lerobot():
    out = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
