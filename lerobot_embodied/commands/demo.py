"""``lerobot demo [key=value ...]``: the main job end to end (:mod:`lerobot_embodied.demo`); prints where it all went."""

from __future__ import annotations

import sys
import time

from lerobot_embodied import demo


def main(tokens: list[str]) -> int:
    """Entry point of ``lerobot demo``; returns the exit status (0 done, 1 a failed step, 2 a usage error)."""
    if any(t in ("-h", "--help") for t in tokens):
        print(demo.__doc__)
        return 0
    t0 = time.perf_counter()
    cfg = demo.parse_demo_args(list(tokens))  # CliError -> exit 2 through the front door
    try:
        res = demo.run_demo(cfg, t0=t0)
    except demo.StepFailedError as e:
        print(f"lerobot demo: {e}", file=sys.stderr)
        return 1
    p = res["paths"]
    load = res["load_average"]
    print(
        f"\n== done in {res['wall_seconds'] / 60:.1f} min (1-min load average {load['mean']:.1f}, max {load['max']:.1f})"
    )
    print(f"report        {p['report']}")
    print(f"BC dataset    {p['dataset_bc']}")
    print(f"BC policy     {p['bc_model']}")
    print(f"DAgger run    {p['dagger']} (rounds.json, dataset/, checkpoints/)")
    print(f"comparison    {p['compare']} (report.md, episodes.jsonl, forest.png)")
    print(
        f"Hub cache     {res['hub_id']} (lerobot hub ls {res['hub_id']}; lerobot hub rm {res['hub_id']} removes it)"
    )
    print(f"fresh eval    {p['hub_eval']}/eval_info.json (videos/ holds MP4s of its first episodes)")
    print(
        f"Rerun         {p['rerun']} (rerun {p['rerun']}; in a browser: lerobot view rrd={p['rerun']} web=true)"
    )
    print(f"plots         {p['learning_curve']}, {p['forest']}")
    print("\n".join(["", "verdict:", *res["verdict"]]))
    return 0
