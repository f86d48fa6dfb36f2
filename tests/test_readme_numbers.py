"""One run per README number (issue 33): every measured figure in README.md's prose is claimed by an anchor below,
and each claim is checked against the committed JSON, generated RESULTS.md block or dated note that contains it.

A figure is a fraction ``k/N``, a p-value ``p = x``, an interval ``[a, b]``, a duration ``x min`` / ``x s`` or an
``a / b / c`` triple. A new figure in the README's prose without a claim here fails
:func:`test_every_readme_figure_has_a_claim`; a claim whose number is not in its source fails its own test. The same
for the parameter counts the policy docs quote (computed from the default config).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
FIGURE = re.compile(
    r"\d+\.\d+ / \d+\.\d+ / \d+\.\d+|\d+/\d+|p = \d[\d.e-]*|\[\d*\.\d+, \d*\.\d+\]|\b\d+(?:\.\d+)? (?:min|s)\b"
)


def _prose(text: str) -> str:
    """The README without fenced code blocks, whitespace runs joined (claims span line breaks)."""
    text = re.sub(r"```.*?```", " ", text, flags=re.S)
    return re.sub(r"\s+", " ", text)


def _learning(name: str) -> dict:
    return json.loads((REPO / "bench" / name).read_text())


def _row(doc: dict, policy: str, steps: int) -> dict:
    return next(r for r in doc["rows"] if r["policy"] == policy and r["steps"] == steps)


def _block(name: str) -> str:
    text = (REPO / "bench" / "RESULTS.md").read_text()
    m = re.search(
        rf"<!-- BEGIN {re.escape(name)}:.*?-->(.*?)<!-- END {re.escape(name)} -->", text, flags=re.S
    )
    assert m, f"no generated block {name!r} in bench/RESULTS.md"
    return m.group(1)


# ---------------------------------------------------------------------------------------------------------------
# The claims: (anchor regex on the README's prose, check(match) raising AssertionError when the source disagrees).


def _check_learning_push(m: re.Match) -> None:
    k, n, f, fn, steps, secs = map(int, m.groups())
    r = _row(_learning("learning_fetchpush.json"), "rh_diffusion", steps)
    assert (r["successes"], r["trials"], r["floor"], fn) == (k, n, f, n)
    assert round(r["train_s"]) == secs, r["train_s"]


def _check_learning_others(m: re.Match) -> None:
    dk, dn, mk, mn = map(int, m.groups())
    doc = _learning("learning_fetchpush.json")
    assert (_row(doc, "diffusion", 5000)["successes"], _row(doc, "diffusion", 5000)["trials"]) == (dk, dn)
    act = _row(doc, "act", 5000)
    assert act["successes"] == act["floor"]  # "a small ACT the floor"
    assert (_row(doc, "mlp", 5000)["successes"], _row(doc, "mlp", 5000)["trials"]) == (mk, mn)


def _check_pickandplace(m: re.Match) -> None:
    rk, rn, dk, dn = map(int, m.groups())
    doc = _learning("learning_fetchpickandplace.json")
    assert (_row(doc, "rh_diffusion", 5000)["successes"], _row(doc, "rh_diffusion", 5000)["trials"]) == (
        rk,
        rn,
    )
    assert (_row(doc, "diffusion", 5000)["successes"], _row(doc, "diffusion", 5000)["trials"]) == (dk, dn)


def _probe_row(cameras: str) -> list[float]:
    note = (REPO / "docs" / "notes" / "cameras.md").read_text()
    m = re.search(
        rf"^\| {re.escape(cameras)} \| 64 \| [^|]+ \| ([^|]+) \| ([^|]+) \| ([^|]+) \|", note, flags=re.M
    )
    assert m, f"no 64 px probe row for {cameras} in docs/notes/cameras.md"
    return [float(x.strip().strip("*")) for x in m.groups()]


def _check_probe(m: re.Match) -> None:
    both, front = [float(x) for x in m.groups()[:3]], [float(x) for x in m.groups()[3:]]
    assert [round(x, 1) for x in _probe_row("front + side")] == both
    assert [round(x, 1) for x in _probe_row("front")] == front


def _check_camera_learning(m: re.Match) -> None:
    k, n, lo, hi, k1, n1 = m.groups()
    note = (REPO / "docs" / "notes" / "cameras.md").read_text()
    assert re.search(rf"\| mlp, defaults \| front \+ side \| \d+ \| {k}/{n} \[{lo}, {hi}\] \|", note)
    assert re.search(rf"\| mlp, defaults[^|]* \| front only \| \d+ \| {k1}/{n1} \[", note)


def _check_camera_push(m: re.Match) -> None:
    k, n, steps = map(int, m.groups())
    doc = _learning("learning_fetchpush_cameras.json")
    r = _row(doc, "mlp", steps)
    assert (r["successes"], r["trials"]) == (k, n), r
    assert steps == max(x["steps"] for x in doc["rows"])  # "after": the run's last checkpoint


def _check_camera_push_rh(m: re.Match) -> None:
    k, n, steps = map(int, m.groups())
    r = _row(_learning("cameras_fetchpush_rh_diffusion.json"), "rh_diffusion", steps)
    assert (r["successes"], r["trials"]) == (k, n), r


def _check_camera_rh(m: re.Match) -> None:
    k, n = map(int, m.groups())
    r = _row(_learning("learning_fetchreach_cameras.json"), "rh_diffusion", 5000)
    assert (r["successes"], r["trials"]) == (k, n), r


def _check_tok_vla_multitask(m: re.Match) -> None:
    g = m.groups()
    rows = {
        (r["task"], r["instruction"].startswith("own")): r
        for r in _learning("tok_vla_multitask.json")["rows"]
    }
    want = [
        ("FetchReach-v4", True),
        ("FetchPush-v4", True),
        ("FetchReach-v4", False),
        ("FetchPush-v4", False),
    ]
    for i, key in enumerate(want):
        assert (rows[key]["successes"], rows[key]["trials"]) == (int(g[2 * i]), int(g[2 * i + 1])), key
    for key, p in zip(want[2:], g[8:]):
        assert f"{rows[key]['mcnemar_p_vs_own']:.3g}" == p, (key, rows[key]["mcnemar_p_vs_own"])


def _check_tok_vla_tokenizers(m: re.Match) -> None:
    qk, qn, uk, un, s0k, s0n, s1k, s1n = map(int, m.groups())
    paired = {r["variant"]: r for r in _learning("tok_vla_tokenizers_seed1.json")["rows"]}
    assert (paired["quantile"]["successes"], paired["quantile"]["trials"]) == (qk, qn)
    assert (paired["uniform"]["successes"], paired["uniform"]["trials"]) == (uk, un)
    assert paired["quantile"]["mcnemar_p_vs_first"] < 0.01  # "beat": paired, significant
    for name, (k, n) in (("tok_vla_learning_fetchpush.json", (s0k, s0n)),
                         ("tok_vla_learning_fetchpush_seed1.json", (s1k, s1n))):  # fmt: skip
        doc = _learning(name)
        assert doc["runs"][0]["seed"] == (0 if name.endswith("push.json") else 1), name
        r = _row(doc, "tok_vla", 5000)
        assert (r["successes"], r["trials"]) == (k, n), name


def _check_metaworld(m: re.Match) -> None:
    lo_k, lo_n, hi_k, hi_n = map(int, m.groups())
    note = (REPO / "docs" / "notes" / "metaworld.md").read_text()
    rh_table = note.split("## Learning from state", 1)[1].split("The `mlp` baseline", 1)[0]
    rows = re.findall(r"^\| ([a-z-]+-v3) \| 50 \| \d+ \| [^|]+ \| (\d+)/(\d+) = ", rh_table, flags=re.M)
    assert len({task for task, _, _ in rows}) == 5, rows  # "five tasks"
    rates = sorted((int(k) / int(n), int(k), int(n)) for _, k, n in rows)
    assert (rates[0][1:], rates[-1][1:]) == ((lo_k, lo_n), (hi_k, hi_n)), rates


def _check_demo(m: re.Match) -> None:
    date, minutes, demos, bc, n, solved, dagger, n2, reload, rn = m.groups()
    note = (REPO / "docs" / "notes" / "bench-findings.md").read_text()
    section = note.split("\n## demo ", 1)[1].split("\n## ", 1)[0]
    # One dated paragraph of the note's demo section holds the run's time and every figure.
    runs = [
        " ".join(p.split())
        for p in section.split("\n\n")
        if p.startswith(date)
        and f"**{minutes} min**" in p
        and all(
            x in " ".join(p.split())
            for x in (f"BC {bc}/{n}", f"DAgger {dagger}/{n2}", f"by id {reload}/{rn}")
        )
    ]
    assert runs, (
        f"no {date} run of {minutes} min with BC {bc}/{n}, DAgger {dagger}/{n2} in bench-findings.md § demo"
    )
    if "quiet" in m.group(0):
        assert any("quiet" in r for r in runs)
    flat = " ".join(section.split())
    assert f"BC on {demos} demos" in flat and f"(floor {solved}/{n})" in flat


def _study_rows(learner: str) -> list[list[str]]:
    """The tested rows (a p value) of a 5-seed DAgger study block: [condition, budget, ..., p, p Holm, TOST]."""
    block = _block(f"dagger/FetchPush-v4/{learner}/5-seeds")
    rows = [
        [c.strip() for c in line.strip("|").split("|")]
        for line in block.splitlines()
        if line.startswith("| ")
    ]
    return [r for r in rows if r[0] in ("nominal", "perturbed") and r[-3] != "-"]


def _rounds_to(value: str, claimed: str) -> bool:
    """``value`` (the block's) rounds to ``claimed`` (the README's, fewer digits allowed)."""
    digits = len(claimed.split(".")[1]) if "." in claimed else 0
    return abs(float(value) - float(claimed)) <= 0.5 * 10**-digits + 1e-12


def _study_row(learner: str, condition: str, labels: str) -> list[str]:
    return next(r for r in _study_rows(learner) if r[0] == condition and r[1].endswith(f"({labels})"))


def _check_dagger_study(m: re.Match) -> None:
    """The mlp sentence: its budget is the study's smallest raw p, BC ahead, and both p values are the row's."""
    labels, raw, holm = m.groups()
    rows = _study_rows("mlp")
    smallest = min(rows, key=lambda r: float(r[-3]))
    assert smallest[1].endswith(f"({labels})"), smallest
    assert smallest[4].startswith("-"), smallest  # DAgger - BC < 0: BC ahead
    assert _rounds_to(smallest[-3], raw), smallest  # paired t over seeds
    assert _rounds_to(smallest[-2], holm), smallest  # Holm over the family
    assert all(float(r[-2]) >= 0.05 for r in rows), "a budget now resolves after Holm: the README says none"


def _check_dagger_study_rh(m: re.Match) -> None:
    """The rh_diffusion sentence: at that budget BC is ahead in both conditions with those Holm p values (< 0.05)."""
    labels, nominal, perturbed = m.groups()
    for condition, holm in (("nominal", nominal), ("perturbed", perturbed)):
        row = _study_row("rh_diffusion", condition, labels)
        assert row[4].startswith("-") and float(row[-2]) < 0.05, row
        assert _rounds_to(row[-2], holm), row


CLAIMS: dict[str, tuple[str, object]] = {
    "learning FetchPush rh_diffusion": (
        r"rh_diffusion scores (\d+)/(\d+) on unseen FetchPush seeds \(floor (\d+)/(\d+)\) after (\d+) steps \((\d+) s,",
        _check_learning_push,
    ),
    "learning FetchPush others": (
        r"LeRobot's diffusion \(64, 128, 256\) (\d+)/(\d+), a small ACT the floor, the `mlp` (\d+)/(\d+)",
        _check_learning_others,
    ),
    "learning PickAndPlace": (r"PickAndPlace: (\d+)/(\d+), diffusion (\d+)/(\d+)", _check_pickandplace),
    "camera probe": (
        r"Front \+ side read FetchReach's goal to ([\d.]+) / ([\d.]+) / ([\d.]+) cm \(x / y / z; front alone "
        r"([\d.]+) / ([\d.]+) / ([\d.]+)\)",
        _check_probe,
    ),
    "camera learning": (
        r"the mlp then reaches (\d+)/(\d+) \[([\d.]+), ([\d.]+)\] \(one camera (\d+)/(\d+)\)",
        _check_camera_learning,
    ),
    "camera push": (
        r"from FetchPush pixels \(200 demos\) it reaches (\d+)/(\d+) after (\d+) steps",
        _check_camera_push,
    ),
    "camera push rh_diffusion": (r"and rh_diffusion (\d+)/(\d+) after (\d+), while", _check_camera_push_rh),
    "camera rh_diffusion": (r"rh_diffusion lags on Reach \((\d+)/(\d+)\)", _check_camera_rh),
    "tok_vla multi-task": (
        r"scores (\d+)/(\d+) and (\d+)/(\d+) with their own instructions, (\d+)/(\d+) and (\d+)/(\d+) with the swapped one "
        r"\(McNemar p = ([\d.e-]+) and p = ([\d.e-]+)\)",
        _check_tok_vla_multitask,
    ),
    "tok_vla tokenizers": (
        r"its defaults \(quantile bins, which beat uniform bins (\d+)/(\d+) to (\d+)/(\d+) paired\) reach (\d+)/(\d+) "
        r"and (\d+)/(\d+) on two training seeds",
        _check_tok_vla_tokenizers,
    ),
    "metaworld": (
        r"rh_diffusion from state, 50 demos, five tasks: (\d+)/(\d+) to (\d+)/(\d+)",
        _check_metaworld,
    ),
    "demo": (
        r"Last measured \((\d{4}-\d\d-\d\d)[^)]*?\b(\d+(?:\.\d+)?) min[^)]*\): BC on (\d+) FetchPush demos (\d+)/(\d+) paired "
        r"seeds \((\d+) start solved\), DAgger (\d+)/(\d+) \([^)]*\), the pushed BC reloaded by id (\d+)/(\d+)\.",
        _check_demo,
    ),
    "dagger study": (
        r"\(smallest: (\d+) labels, BC ahead, p = ([\d.]+), Holm ([\d.]+)\)",
        _check_dagger_study,
    ),
    "dagger study rh_diffusion": (
        r"with `rh_diffusion` BC is ahead at (\d+) labels, nominal and perturbed \(Holm ([\d.]+) and ([\d.]+)\)",
        _check_dagger_study_rh,
    ),
}


def test_every_readme_figure_has_a_claim():
    prose = _prose(README.read_text())
    spans = [m.span() for pattern, _ in CLAIMS.values() for m in re.finditer(pattern, prose)]
    loose = [
        f.group(0) + f"  (...{prose[max(0, f.start() - 60) : f.end() + 20]}...)"
        for f in FIGURE.finditer(prose)
        if not any(a <= f.start() and f.end() <= b for a, b in spans)
    ]
    assert not loose, "README figures no claim in tests/test_readme_numbers.py traces:\n" + "\n".join(loose)


@pytest.mark.parametrize("name", list(CLAIMS))
def test_readme_claim_matches_its_source(name):
    pattern, check = CLAIMS[name]
    matches = list(re.finditer(pattern, _prose(README.read_text())))
    assert len(matches) == 1, f"the README's {name!r} sentence is gone or repeated: update CLAIMS"
    check(matches[0])


def test_readme_stats_example_is_what_the_command_prints():
    from lerobot_embodied_eval.intervals import proportion_ci

    m = re.search(
        r"lerobot stats ci (\d+) (\d+) +# \d+/\d+ = ([\d.]+) +\[([\d.]+), ([\d.]+)\]", README.read_text()
    )
    assert m, "the README's `lerobot stats ci` example is gone"
    ci = proportion_ci(int(m.group(1)), int(m.group(2)))
    assert [f"{x:.3f}" for x in (ci.estimate, ci.low, ci.high)] == list(m.groups()[2:])


def test_rh_diffusion_parameter_counts_in_the_docs():
    """The docs quote the trainable U-Net (0.47 M) and its EMA copy separately (issue 33: "~0.9 M" was both)."""
    from lerobot.configs.types import FeatureType
    from lerobot.envs.utils import env_to_policy_features
    from lerobot_env_embodied import FetchEnv
    from lerobot_policy_rh_diffusion import RhDiffusionConfig
    from lerobot_policy_rh_diffusion.modeling_rh_diffusion import RhDiffusionPolicy

    feats = env_to_policy_features(FetchEnv(task="FetchPush-v4"))
    cfg = RhDiffusionConfig(device="cpu", push_to_hub=False)
    cfg.input_features = {k: v for k, v in feats.items() if v.type is not FeatureType.ACTION}
    cfg.output_features = {k: v for k, v in feats.items() if v.type is FeatureType.ACTION}
    policy = RhDiffusionPolicy(cfg)
    trainable = sum(p.numel() for p in policy.parameters() if p.requires_grad) / 1e6
    ema = sum(p.numel() for p in policy.ema_model.parameters()) / 1e6
    rh_readme = re.sub(r"\s+", " ", (REPO / "policies" / "rh_diffusion" / "README.md").read_text())
    assert f"a {trainable:.2f} M-parameter" in rh_readme and f"(a second {ema:.2f} M copy)" in rh_readme
    assert f"a {trainable:.2f} M-parameter" in (REPO / "docs" / "policies.md").read_text()
    assert not re.search(r"0\.9 M|~0\.9", rh_readme)
