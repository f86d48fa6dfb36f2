"""``lerobot experiment NAME [key=value ...] out=DIR``: experiments that check the theory behind the suite.

Each experiment trains small policies in process, evaluates them on seeded episodes and writes ``out/report.md``,
``out/report.json`` and a PNG. ``lerobot experiment NAME --help`` lists its options and defaults.

| name | claim |
|---|---|
| ``compounding`` | behaviour cloning's excess cost grows ~T^2 with the horizon T, DAgger's ~T |
| ``multimodality`` | on bimodal demos an MSE policy averages the modes into a collision; rh_diffusion picks one |
| ``ensembling`` | temporal-ensembling decay m trades reaction lag against smoothness after a disturbance |
| ``randomization`` | does randomized friction trade peak success for a bounded worst case? not reproduced here |

The ``randomization`` claim is what the experiment tests, not a finding: the suite's own run does not reproduce it
(``docs/notes/bench-findings.md``, section randomization).
"""

from __future__ import annotations

EXPERIMENTS: dict[str, tuple[str, str]] = {
    "compounding": ("lerobot_embodied.experiments.compounding", "CompoundingConfig"),
    "multimodality": ("lerobot_embodied.experiments.multimodality", "MultimodalityConfig"),
    "ensembling": ("lerobot_embodied.experiments.ensembling", "EnsemblingConfig"),
    "randomization": ("lerobot_embodied.experiments.randomization", "RandomizationExperimentConfig"),
}
