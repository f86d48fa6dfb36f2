"""Start-up of the front door: wall time of fresh ``lerobot`` processes against LeRobot's own imports, in one run.

    python bench/startup.py [--repeats 5] [--json PATH] [--write-results]

Rows (median of ``--repeats`` fresh processes each, measured in alternation so load drifts hit every row alike):

* ``lerobot info`` (targets <= 3 s on a quiet core) and ``lerobot stats ci 42 50`` (<= 1 s);
* the reference: ``python -c "import lerobot.policies, lerobot.envs.configs"``, the LeRobot imports every command
  that builds a policy or an env pays, and ``python -c "import scipy.stats"``, what the statistics commands pay.

Then the evidence of what is left: ``python -X importtime`` of each command, aggregated to the top-level package
that each import's own time belongs to (``lerobot``, ``torch``, ``scipy``, ...), largest first. The 1-min load is
printed beside the timings: start-up is CPU-bound, so it scales with the load.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import BIN, subprocess_env, write_results_block

COMMANDS: dict[str, list[str]] = {
    "lerobot info": [str(BIN / "lerobot"), "info"],
    "lerobot stats ci 42 50": [str(BIN / "lerobot"), "stats", "ci", "42", "50"],
    "import lerobot.policies, lerobot.envs.configs (LeRobot)": [
        sys.executable, "-c", "import lerobot.policies, lerobot.envs.configs"],
    "import scipy.stats (SciPy)": [sys.executable, "-c", "import scipy.stats"],
}  # fmt: skip
TARGETS = {"lerobot info": 3.0, "lerobot stats ci 42 50": 1.0}
#: What ``-X importtime`` runs for each front-door command (the same entry point, in one interpreter).
IMPORTTIME = {
    "lerobot info": "from lerobot_embodied.cli import main; main(['info'])",
    "lerobot stats ci 42 50": "from lerobot_embodied.cli import main; main(['stats', 'ci', '42', '50'])",
}
_LINE = re.compile(r"^import time:\s+(\d+) \|\s+(\d+) \|(\s*)(\S+)$")


def wall_seconds(cmd: list[str]) -> float:
    """Wall seconds of one fresh process running ``cmd`` (its output discarded; it must succeed)."""
    t0 = time.perf_counter()
    subprocess.run(cmd, env=subprocess_env(1), check=True, capture_output=True)
    return time.perf_counter() - t0


def self_time_by_package(importtime_log: str) -> dict[str, float]:
    """Seconds of import self-time per top-level package from ``python -X importtime`` stderr, largest first."""
    out: dict[str, float] = {}
    for line in importtime_log.splitlines():
        m = _LINE.match(line)
        if m:
            top = m.group(4).split(".", 1)[0]
            out[top] = out.get(top, 0.0) + int(m.group(1)) / 1e6
    return dict(sorted(out.items(), key=lambda kv: -kv[1]))


def importtime(code: str) -> dict[str, float]:
    """:func:`self_time_by_package` of ``python -X importtime -c code``."""
    proc = subprocess.run([sys.executable, "-X", "importtime", "-c", code], env=subprocess_env(1),
                          capture_output=True, text=True, check=True)  # fmt: skip
    return self_time_by_package(proc.stderr)


def measure(repeats: int) -> dict:
    """Median wall seconds per row over ``repeats`` alternating rounds, and the importtime evidence."""
    times: dict[str, list[float]] = {name: [] for name in COMMANDS}
    loads = []
    for _ in range(repeats):
        loads.append(os.getloadavg()[0])
        for name, cmd in COMMANDS.items():
            times[name].append(wall_seconds(cmd))
    rows = {name: {"median_s": statistics.median(t), "runs_s": t} for name, t in times.items()}
    evidence = {name: importtime(code) for name, code in IMPORTTIME.items()}
    return {"rows": rows, "evidence": evidence, "load_1min": loads, "repeats": repeats,
            "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}  # fmt: skip


def results_text(report: dict, command: str) -> str:
    """The RESULTS.md block: the timing table with targets and the importtime evidence per command."""
    loads = report["load_1min"]
    lines = [
        "## start-up",
        "",
        f"`{command}` ({report['date']}; median of {report['repeats']} fresh processes, 1-min load "
        f"{min(loads):.1f}-{max(loads):.1f}):",
        "",
        "| process | median wall (s) | target |",
        "|---|---|---|",
    ]
    for name, row in report["rows"].items():
        target = TARGETS.get(name)
        verdict = (
            "" if target is None else f"<= {target:g} s: {'met' if row['median_s'] <= target else 'not met'}"
        )
        lines.append(f"| `{name}` | {row['median_s']:.2f} | {verdict} |")
    lines += [
        "",
        "Import self-time by top-level package (`python -X importtime`, seconds, the six largest):",
        "",
    ]
    for name, packages in report["evidence"].items():
        top = ", ".join(f"{pkg} {sec:.2f}" for pkg, sec in list(packages.items())[:6])
        lines.append(f"- `{name}`: {top}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Measure, print the block, optionally write it into RESULTS.md and a JSON."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5, help="fresh processes per row (median)")
    ap.add_argument("--json", default=None, help="also write the measurements here")
    ap.add_argument(
        "--write-results", action="store_true", help="fill the `startup` block of bench/RESULTS.md"
    )
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error(f"--repeats must be >= 1, got {args.repeats}")
    report = measure(args.repeats)
    command = "python bench/startup.py" + (f" --repeats {args.repeats}" if args.repeats != 5 else "")
    text = results_text(report, command)
    print(text)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2))
    if args.write_results:
        write_results_block("startup", command, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
