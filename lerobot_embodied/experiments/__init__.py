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
(``bench/RESULTS.md``, section randomization).
"""

from __future__ import annotations

import importlib
import sys

from lerobot_embodied.args import CliError

EXPERIMENTS: dict[str, tuple[str, str]] = {
    "compounding": ("lerobot_embodied.experiments.compounding", "CompoundingConfig"),
    "multimodality": ("lerobot_embodied.experiments.multimodality", "MultimodalityConfig"),
    "ensembling": ("lerobot_embodied.experiments.ensembling", "EnsemblingConfig"),
    "randomization": ("lerobot_embodied.experiments.randomization", "RandomizationExperimentConfig"),
}

USAGE = "usage: lerobot experiment {" + ",".join(EXPERIMENTS) + "} [key=value ...] out=DIR"


def main(argv: list[str] | None = None) -> int:
    """``lerobot experiment NAME [key=value ...]``: run one experiment and print where its report went."""
    from lerobot_embodied.args import parse_config

    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(USAGE + "\n\n" + (__doc__ or ""))
        return 0 if argv else 2
    name, tokens = argv[0], argv[1:]
    if name not in EXPERIMENTS:
        raise CliError(f"unknown experiment {name!r}. Experiments: {', '.join(EXPERIMENTS)}.")
    module = importlib.import_module(EXPERIMENTS[name][0])
    cls = getattr(module, EXPERIMENTS[name][1])
    if any(t in ("-h", "--help") for t in tokens):
        print(f"usage: lerobot experiment {name} [key=value ...]\n\n{(module.__doc__ or '').strip()}\n")
    try:
        cfg = parse_config(cls, tokens, command=f"experiment {name}")
    except SystemExit as e:  # --help: draccus listed every option with its default
        return e.code if isinstance(e.code, int) else 0
    result = module.run(cfg)
    print(f"{name}: report {result['report_md']}, data {result['report_json']}, plot {result['plot']}")
    for line in result.get("verdict", []):
        print(f"  {line}")
    return 0
