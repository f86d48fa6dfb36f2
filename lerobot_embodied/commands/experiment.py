"""``lerobot experiment NAME [key=value ...] out=DIR``: run one of the experiments (:mod:`lerobot_embodied.experiments`)
and print where its report went; ``lerobot experiment NAME --help`` lists its options and defaults."""

from __future__ import annotations

import importlib
import sys

from lerobot_embodied import experiments
from lerobot_embodied.args import CliError
from lerobot_embodied.experiments import EXPERIMENTS

USAGE = "usage: lerobot experiment {" + ",".join(EXPERIMENTS) + "} [key=value ...] out=DIR"


def main(argv: list[str] | None = None) -> int:
    """``lerobot experiment NAME [key=value ...]``: run one experiment and print where its report went."""
    from lerobot_embodied.args import parse_config

    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(USAGE + "\n\n" + (experiments.__doc__ or ""))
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
