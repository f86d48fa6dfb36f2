"""lerobot_embodied.plugins: ``lerobot info`` reads the plugins' types from source, and that list is exactly what
LeRobot's registries hold after its own discovery imports them; ``info`` and ``stats`` import no lerobot (issue 17
item 7)."""

from __future__ import annotations

import subprocess
import sys

from lerobot_embodied.plugins import declared_types, registered_types


def test_types_read_from_source_equal_the_registries_after_the_imports():
    declared = declared_types()
    assert declared == registered_types()  # kind, name, defining module, distribution, version
    assert {(t.kind, t.name) for t in declared} >= {("policy", "rh_diffusion"), ("policy", "mlp"),
                                                    ("policy", "dagger"), ("policy", "tok_vla"),
                                                    ("env", "fetch"), ("env", "obstacle")}  # fmt: skip


def test_info_and_stats_import_no_lerobot_torch_or_transformers():
    code = (
        "import sys\n"
        "from lerobot_embodied.cli import main\n"
        "assert main(['info']) == 0 and main(['stats', 'ci', '42', '50']) == 0\n"
        "heavy = sorted(m for m in ('lerobot', 'torch', 'transformers', 'peft', 'diffusers') if m in sys.modules)\n"
        "print('HEAVY', heavy)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "rh_diffusion" in out and "42/50" in out
    assert "HEAVY []" in out, out
