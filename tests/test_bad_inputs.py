"""The bad-input table (issue 19): each row a ``lerobot`` command run in-process, its exit code and a phrase its
message must contain; data-loss rows also assert that the user's files are still there.

Rows are tiny (no row records more than one FetchReach episode, trains or rolls out anything) so the module runs in
seconds. API rows below the table check the pieces the commands share (the overwrite rule, Hub verification,
DAgger's resume identity) where a command would have to run a whole job to reach them.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from lerobot_embodied import hub
from lerobot_embodied.cli import main
from lerobot_embodied.durable import RUN_MARKER, mark_run, safe_remove_output

TINY_DAGGER = [
    "env=fetch",
    "env.task=FetchReach-v4",
    "policy.learner.type=rh_diffusion",
    "policy.learner.horizon=8",
    "policy.learner.n_action_steps=4",
    "policy.learner.down_dims=[32,64]",
    "rounds=1",
    "episodes_per_round=2",
    "beta=constant:0.5",
    "steps_per_round=3",
    "batch_size=8",
    "eval_episodes=2",
    "n_envs=1",
    "seed=0",
    "repo_id=local/dagger_bad_inputs",
]


@pytest.fixture(autouse=True)
def _hub_cache(tmp_path, monkeypatch):
    """Every row gets its own Hub cache and LeRobot home (nothing outside ``tmp_path`` is touched)."""
    monkeypatch.setenv("HF_HUB_CACHE", str(tmp_path / "hub"))
    monkeypatch.setenv("HF_LEROBOT_HOME", str(tmp_path / "lerobot_home"))


@pytest.fixture(autouse=True)
def _logging_handlers():
    """Drop the log handlers a row's LeRobot script installed: they hold that row's captured stderr, closed after it."""
    import logging

    before = logging.root.handlers[:]
    yield
    logging.root.handlers[:] = before


def _user_folder(tmp: Path) -> Path:
    """A user's folder with a file in it (what overwrite=true must never delete)."""
    u = tmp / "u"
    u.mkdir()
    (u / "thesis.txt").write_text("x")
    return u


def _fake_dataset(root: Path, *extra: str) -> Path:
    """A folder LeRobot would recognise as a dataset (meta/info.json), plus ``extra`` foreign files."""
    (root / "meta").mkdir(parents=True)
    (root / "meta" / "info.json").write_text(json.dumps({"codebase_version": "v3.0", "features": {}}))
    for name in extra:
        (root / name).write_text("mine")
    return root


def _push_tiny_policy(tmp: Path, repo_id: str = "org/tiny") -> dict[str, Path]:
    """Push a tiny config.json + model.safetensors to the row's Hub cache; returns the pushed files."""
    import torch
    from safetensors.torch import save_file

    src = tmp / "src"
    src.mkdir(exist_ok=True)
    save_file({"w": torch.arange(64, dtype=torch.float32)}, str(src / "model.safetensors"))
    (src / "config.json").write_text(json.dumps({"type": "act", "value": 1}))
    files = {p.name: p for p in src.iterdir()}
    hub.push_folder(files, repo_id, message="tiny")
    return files


def _blob_of(repo_id: str, name: str) -> Path:
    snap = hub.resolve_revision(repo_id)
    return (snap / name).resolve()


def _corrupt(repo_id: str, name: str, *, truncate: bool = False) -> None:
    blob = _blob_of(repo_id, name)
    data = bytearray(blob.read_bytes())
    blob.chmod(0o644)
    if truncate:
        blob.write_bytes(bytes(data[: len(data) // 2]))
    else:
        data[len(data) // 2] ^= 0x01  # one flipped bit
        blob.write_bytes(bytes(data))


@functools.cache
def _tiny_dagger_config():
    """The DaggerRunConfig of :data:`TINY_DAGGER` (draccus builds its parser in seconds: parse once)."""
    from lerobot_embodied.commands.dagger import dagger_config

    return dagger_config([*TINY_DAGGER, "out=unused"])


def _dagger_run_on_disk(tmp: Path) -> Path:
    """``out/rounds.json`` as a run of :data:`TINY_DAGGER` leaves it after round 0 (no training needed)."""
    from lerobot_embodied.dagger.runfile import config_summary

    out = tmp / "dagger_run"
    out.mkdir()
    record = {"round": 0, "beta": 1.0, "episodes": 2, "success_rate": 0.5}
    config = config_summary(_tiny_dagger_config())
    (out / "rounds.json").write_text(json.dumps({"config": config, "rounds": [record]}))
    return out


def _with(tokens: list[str], **changes: str) -> list[str]:
    """``tokens`` with ``key=value`` replaced (or added) for each change (``env_task`` means ``env.task``)."""
    changes = {k.replace("env_", "env."): v for k, v in changes.items()}
    kept = [t for t in tokens if t.split("=", 1)[0] not in changes]
    return kept + [f"{k}={v}" for k, v in changes.items()]


def _write(path, text: str) -> str:
    """Write ``text`` at ``path`` and return the path as a command argument."""
    path.write_text(text)
    return str(path)


@dataclass
class Row:
    """One bad input: ``argv(tmp_path)`` builds the command after setting up its files."""

    name: str
    argv: Callable[[Path], list[str]]
    code: int
    phrase: str
    keep: list[str] = field(default_factory=list)  # paths under tmp_path that must still exist afterwards
    absent: list[str] = field(default_factory=list)  # paths under tmp_path that must not exist afterwards
    # folders under tmp_path left byte-identical afterwards (no file changed, removed or added)
    untouched: list[str] = field(default_factory=list)


def _contents(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (relative path -> bytes): what a data-loss row compares before and after."""
    return {
        p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }


def _user_reports(tmp: Path, name: str = "u", *files: str) -> Path:
    """A user's folder holding their own ``report.md`` and ``report.json`` (and ``files``)."""
    u = tmp / name
    u.mkdir()
    for f in ("report.md", "report.json", *files):
        (u / f).write_text(f"the user's own {f}\n")
    return u


def _reach_checkpoint(tmp: Path) -> Path:
    """An untrained tiny mlp saved as lerobot-train's ``pretrained_model`` for FetchReach-v4, with the
    ``train_config.json`` env section lerobot-train writes beside it."""
    from lerobot_env_embodied import FetchEnv
    from lerobot_policy_mlp import MlpConfig
    from tiny import save_untrained

    env_cfg = FetchEnv(task="FetchReach-v4")
    path = save_untrained(
        MlpConfig(hidden_dims=(8,), device="cpu", push_to_hub=False), env_cfg, tmp / "reach"
    )
    env = {"type": "fetch", "task": "FetchReach-v4", "obs_layout": env_cfg.obs_layout}
    (path / "train_config.json").write_text(json.dumps({"env": env, "dataset": {"root": None}}))
    return path


def _train(tmp: Path, *extra: str) -> list[str]:
    return [
        "train",
        "policy=mlp",
        "dataset.repo_id=local/x",
        f"dataset.root={tmp / 'nope'}",
        "steps=2",
        *extra,
    ]


def _mkdirs(path: Path) -> Path:
    path.mkdir(parents=True)
    return path.parent


def _retyped(folder: Path, policy_type: str) -> Path:
    """``folder`` with its config.json's ``type`` changed (another policy's config over these weights)."""
    cfg = json.loads((folder / "config.json").read_text())
    (folder / "config.json").write_text(json.dumps({**cfg, "type": policy_type}))
    return folder


def _without(folder: Path, name: str) -> Path:
    (folder / name).unlink()
    return folder


def _rec(*extra: str) -> list[str]:
    return ["record-demos", "env=fetch", "env.task=FetchReach-v4", "episodes=1", *extra]


def _dagger_resume(**changes: str) -> Callable[[Path], list[str]]:
    def argv(tmp: Path) -> list[str]:
        out = _dagger_run_on_disk(tmp)
        return ["dagger", *_with(TINY_DAGGER, **changes), f"out={out}", "resume=true"]

    return argv


def _hub_row(command: Callable[[Path], list[str]], *, truncate: bool = False) -> Callable[[Path], list[str]]:
    def argv(tmp: Path) -> list[str]:
        _push_tiny_policy(tmp)
        _corrupt("org/tiny", "model.safetensors", truncate=truncate)
        return command(tmp)

    return argv


TORN_CONFIG = '{"type": "ml'  # a config.json cut off mid-write


def _file(tmp: Path, name: str, text: str) -> Path:
    (tmp / name).write_text(text)
    return tmp / name


def _policy_folder(tmp: Path, config: str = '{"type": "act"}') -> Path:
    """A pretrained_model-like folder (config.json + a tiny model.safetensors)."""
    import torch
    from safetensors.torch import save_file

    src = tmp / "policy"
    src.mkdir(exist_ok=True)
    save_file({"w": torch.zeros(4)}, str(src / "model.safetensors"))
    (src / "config.json").write_text(config)
    return src


def _compare(tmp: Path, *extra: str) -> list[str]:
    return ["compare", f"policy_a={tmp / 'missing'}", f"policy_b={tmp / 'missing'}", "env=fetch",
            "env.task=FetchReach-v4", "trials=2", f"out={tmp / 'c'}", *extra]  # fmt: skip


def _torn_compare_config(tmp: Path) -> list[str]:
    mark_run(tmp / "c", "compare")  # a folder compare claimed, killed while writing its config
    (tmp / "c" / "compare_config.json").write_text('{"identity": {"policy_a": ')
    pol = _policy_folder(tmp)
    return [*_compare(tmp)[:1], f"policy_a={pol}", f"policy_b={pol}", *_compare(tmp)[3:]]


def _aged(path: Path) -> Path:
    """``path`` dated an hour back (older than the test process: a leftover of an earlier run)."""
    import os
    import time

    old = time.time() - 3600
    os.utime(path, (old, old))
    return path


def _killed_push_leftovers(tmp: Path) -> list[str]:
    """A pushed repo plus what a push killed mid-way leaves: a staging folder and a snapshot with no record."""
    _push_tiny_policy(tmp)
    folder = tmp / "hub" / "models--org--tiny"
    (folder / f".staging-{'a' * 8}").mkdir()
    (folder / f".staging-{'a' * 8}" / "blob-x").write_text("half")
    _aged(folder / f".staging-{'a' * 8}")
    (folder / "snapshots" / ("0" * 40)).mkdir()
    _aged(folder / "snapshots" / ("0" * 40))
    return ["hub", "gc"]


def _killed_recording(tmp: Path) -> list[str]:
    _aged(_fake_dataset(tmp / ".demos.partial-abcd1234"))
    return _rec(f"root={tmp / 'demos'}", "repo_id=local/demos")


ROWS = [
    # 1. overwrite=true deletes only what the suite wrote.
    Row("record overwrite of a user folder", lambda t: _rec(f"root={_user_folder(t)}", "overwrite=true"),
        2, "not a LeRobotDataset", keep=["u/thesis.txt"]),
    Row("record overwrite of a dataset with the user's files beside it",
        lambda t: _rec(f"root={_fake_dataset(t / 'u', 'thesis.txt')}", "overwrite=true"),
        2, "not part of the dataset (thesis.txt)", keep=["u/thesis.txt", "u/meta/info.json"]),
    Row("record overwrite of a file", lambda t: _rec(f"root={_user_folder(t) / 'thesis.txt'}", "overwrite=true"),
        2, "is a file", keep=["u/thesis.txt"]),
    Row("demo overwrite of a user folder", lambda t: ["demo", f"out={_user_folder(t)}", "overwrite=true"],
        2, f"no {RUN_MARKER} marker", keep=["u/thesis.txt"]),
    # 2. record-demos validates repo_id like the hub commands.
    Row("record repo_id escaping the dataset home", lambda t: _rec("repo_id=../../victim"),
        2, "Invalid repo id '../../victim'", absent=["victim", "lerobot_home/victim"]),
    Row("record repo_id with three parts", lambda t: _rec("repo_id=a/b/c"), 2, "use the form org/name"),
    # 3. Hub blobs are checked against their sha256 names.
    Row("pull of a flipped byte", _hub_row(lambda t: ["pull", "org/tiny"]),
        2, "model.safetensors: content hashes to"),
    Row("pull --to of a truncated blob", _hub_row(lambda t: ["pull", "org/tiny", "--to", str(t / "copy")],
                                                  truncate=True),
        2, "corrupt or truncated", absent=["copy"]),
    Row("hub verify finds a flipped byte", _hub_row(lambda t: ["hub", "verify"]), 1, "1 corrupt"),
    Row("hub verify ID finds a truncated blob", _hub_row(lambda t: ["hub", "verify", "org/tiny"], truncate=True),
        1, "CORRUPT  model    org/tiny"),
    Row("eval of a corrupt cached policy", _hub_row(lambda t: ["eval", "policy.path=org/tiny", "env=fetch"]),
        2, "lerobot push SRC org/tiny"),
    Row("compare of a corrupt cached policy",
        _hub_row(lambda t: ["compare", "policy_a=org/tiny", "policy_b=org/tiny", "env=fetch", f"out={t / 'c'}"]),
        2, "is corrupt"),
    Row("hub verify of an id not in the cache", lambda t: ["hub", "verify", "org/none"], 2, "not in the local cache"),
    # 4. A DAgger resume with different run-defining arguments is refused, naming the keys.
    Row("dagger resume with another beta", _dagger_resume(beta="constant:0.3"),
        2, "beta: 'constant:0.5' recorded, 'constant:0.3' now", keep=["dagger_run/rounds.json"]),
    Row("dagger resume with another task", _dagger_resume(env_task="FetchPush-v4"),
        2, "env.task: 'FetchReach-v4' recorded, 'FetchPush-v4' now"),
    # 9. A failed start does not claim the output folder.
    Row("compare with a missing policy leaves no compare_config.json",
        lambda t: ["compare", f"policy_a={t / 'missing'}", f"policy_b={t / 'missing'}", "env=fetch",
                   "env.task=FetchReach-v4", "trials=2", f"out={t / 'c'}"],
        2, "Cannot load policy", absent=["c/compare_config.json"]),
    Row("dagger root=EXISTING says the root is not a run",
        lambda t: ["dagger", *TINY_DAGGER, f"out={t / 'run'}", f"root={_user_folder(t)}"],
        2, "no DAgger run in", keep=["u/thesis.txt"], absent=["run/rounds.json"]),
    # 8. Nothing silently accepted.
    Row("stats plan with negative trials", lambda t: ["stats", "plan", "--p1", "0.8", "--p2", "0.5", "--trials", "-5"],
        2, "`--trials` must be a whole number >= 1 (trials per arm). Got -5."),
    Row("stats plan with p1 = 0 names the user's values",
        lambda t: ["stats", "plan", "--p1", "0", "--p2", "0.5"], 2, "`p1` = 0 and `p2` = 0.5"),
    Row("stats report over an empty CSV", lambda t: ["stats", "report", _write(t / "e.csv", "policy,trial,success\n")],
        2, "no trials found"),
    Row("stats report over an eval_info with zero episodes",
        lambda t: ["stats", "report", _write(t / "e.json", '{"per_task": [{"task_group": "g", "metrics": '
                                                        '{"successes": []}}]}')],
        2, "has zero trials"),
    # 6. One line, naming the value and the fix, for what a user can get wrong by typing (the front door's handler).
    Row("train with a missing dataset.root names it",
        lambda t: ["train", "policy=mlp", "dataset.repo_id=local/x", f"dataset.root={t / 'nope'}", "steps=2",
                   f"output_dir={t / 'o'}"],
        2, "dataset.root does not exist"),
    Row("eval with a missing policy.path names it",
        lambda t: ["eval", f"policy.path={t / 'nope'}", "env=fetch", "env.task=FetchReach-v4"],
        2, "policy.path does not exist"),
    Row("record episodes=abc names the key", lambda t: _rec("episodes=abc", f"root={t / 'r'}"),
        2, "episodes='abc': Couldn't parse 'abc' into an int"),
    Row("compare with a negative seed", lambda t: _compare(t, "seed=-3"), 2, "`seed` must be >= 0"),
    Row("compare over a torn compare_config.json names the file", _torn_compare_config,
        2, "malformed JSON in"),
    Row("push --eval-info of a missing file",
        lambda t: ["push", str(_policy_folder(t)), "org/tiny", "--eval-info", str(t / "missing.json")],
        2, "missing.json): check the path"),
    Row("push --eval-info of malformed JSON",
        lambda t: ["push", str(_policy_folder(t)), "org/tiny", "--eval-info", str(_file(t, "e.json", "{not json"))],
        2, "malformed JSON in"),
    Row("push --eval-info of JSON of the wrong shape",
        lambda t: ["push", str(_policy_folder(t)), "org/tiny", "--eval-info", str(_file(t, "e.json", "[1, 2]"))],
        2, "has no `per_task` list"),
    Row("pull --to a file", lambda t: [_push_tiny_policy(t) and "pull", "org/tiny", "--to", str(_file(t, "afile", "x"))],
        2, "not a folder", keep=["afile"]),
    Row("eval of a policy folder with a truncated config.json",
        lambda t: ["eval", f"policy.path={_policy_folder(t, config=TORN_CONFIG)}", "env=fetch",
                   "env.task=FetchReach-v4"],
        2, "malformed JSON in"),
    # 7. A config's own __post_init__ message reaches the user (draccus said "Couldn't instantiate class").
    Row("train with n_action_steps > horizon says the config's fix",
        lambda t: ["train", "policy=rh_diffusion", "policy.horizon=8", "policy.n_action_steps=12",
                   "dataset.repo_id=local/x", f"dataset.root={t / 'nope'}", "steps=2"],
        2, "Lower --policy.n_action_steps or raise --policy.horizon"),
    # 5. Bounded work: validated first, capped above a documented size, and said so.
    Row("stats compare with thousands of trials skips the exact unconditional tests and says so",
        lambda t: ["stats", "compare", "2400", "4000", "2300", "4000"], 0, "Barnard and Boschloo exact tests skipped"),
    Row("compare sequential with max_discordant above the cap is refused before any work",
        lambda t: _compare(t, "trials=1000000", "sequential=true", "max_discordant=5000"),
        2, "`max_discordant` must be <= 1000", absent=["c/compare_config.json"]),
    # 10. Leftovers of killed pushes and recordings are cleaned.
    Row("hub gc removes a killed push's staging folder and orphan snapshot", _killed_push_leftovers,
        0, "2 leftovers of killed pushes removed",
        absent=[f"hub/models--org--tiny/.staging-{'a' * 8}", f"hub/models--org--tiny/snapshots/{'0' * 40}"]),
    Row("record-demos removes a killed recording's partial copy of the same root", _killed_recording,
        0, "expert success rate", absent=[".demos.partial-abcd1234"]),
    # 11. Issue 35: every writer refuses a folder it did not write; nothing silently replaced.
    Row("stats report --out a folder with the user's report.md",
        lambda t: ["stats", "report", _write(t / "t.csv", "policy,trial,success\na,0,1\na,1,0\n"), "--out",
                   str(_user_reports(t))],
        2, "refusing to write into", untouched=["u"]),
    Row("stats simulate --budget 0 is refused, not replaced by the default",
        lambda t: ["stats", "simulate", "--p1", "0.8", "--p2", "0.6", "--sims", "10", "--budget", "0"],
        2, "`--budget` must be a whole number >= 1 (pairs per simulated trial; leave it out for 3x the fixed-n "
           "design). Got 0."),
    Row("eval of a FetchReach checkpoint on env=obstacle names the shapes",
        lambda t: ["eval", f"policy.path={_reach_checkpoint(t)}", "env=obstacle", "eval.n_episodes=1"],
        2, "action: 4 entries trained, 2 given; observation.environment_state: 6 entries trained, 2 given"),
    Row("eval of a FetchReach checkpoint on FetchPush names the task, not the layout",
        lambda t: ["eval", f"policy.path={_reach_checkpoint(t)}", "env=fetch", "env.task=FetchPush-v4"],
        2, "(observation.environment_state: 6 entries trained, 15 given). Evaluate it on the env it was trained "
           "on (env=fetch env.task=FetchReach-v4 env.obs_layout=relative)"),
    Row("compare out=DIR with the user's report.md and report.json",
        lambda t: ["compare", f"policy_a={_reach_checkpoint(t)}", f"policy_b={t / 'reach'}", "env=fetch",
                   "env.task=FetchReach-v4", "trials=2", f"out={_user_reports(t)}"],
        2, "refusing to write into", untouched=["u"]),
    Row("eval backend=serial output_dir=DIR with the user's summary.json",
        lambda t: ["eval", "backend=serial", f"policy.path={_reach_checkpoint(t)}", "env=fetch",
                   "env.task=FetchReach-v4", "eval.n_episodes=1", f"output_dir={_user_reports(t, 'u', 'summary.json')}"],
        2, "give another folder (output_dir=NEW_DIR)", untouched=["u"]),
    Row("view save= over a user's file",
        lambda t: ["view", "dataset.repo_id=local/x", f"dataset.root={_fake_dataset(t / 'd')}",
                   f"save={_user_reports(t) / 'report.md'}"],
        2, "refusing to write a recording over", untouched=["u"]),
    Row("train output_dir= a finished run names resume=true",
        lambda t: _train(t, f"output_dir={_mkdirs(t / 'o' / 'checkpoints')}"),
        2, "already holds a training run; pass resume=true to continue it", keep=["o/checkpoints"]),
    Row("train output_dir= a user folder", lambda t: _train(t, f"output_dir={_user_reports(t)}"),
        2, "refusing to write into", untouched=["u"]),
    Row("train resume=true where no checkpoint was saved",
        lambda t: _train(t, f"output_dir={_mkdirs(t / 'o' / 'checkpoints')}", "resume=true"),
        2, "holds no checkpoint to resume"),
    Row("train dataset.root= a file names the key",
        lambda t: ["train", "policy=mlp", "dataset.repo_id=local/x", f"dataset.root={_file(t, 'afile', 'x')}",
                   "steps=2", f"output_dir={t / 'o'}"],
        2, "dataset.root is a file, not a folder", keep=["afile"]),
    Row("eval policy.path= a folder without config.json",
        lambda t: ["eval", f"policy.path={_without(_policy_folder(t), 'config.json')}", "env=fetch",
                   "env.task=FetchReach-v4", f"output_dir={t / 'e'}"],
        2, "config.json not found in"),
    Row("eval policy.path= a folder without model.safetensors",
        lambda t: ["eval", f"policy.path={_without(_reach_checkpoint(t), 'model.safetensors')}", "env=fetch",
                   "env.task=FetchReach-v4", "eval.n_episodes=1", f"output_dir={t / 'e'}"],
        2, "a policy folder holds config.json and model.safetensors"),
    Row("eval policy.path= a folder whose config.json is of another policy type",
        lambda t: ["eval", f"policy.path={_retyped(_reach_checkpoint(t), 'rh_diffusion')}", "env=fetch",
                   "env.task=FetchReach-v4", "eval.n_episodes=1"],
        2, "is not a valid 'rh_diffusion' config (The fields `hidden_dims`"),
    Row("eval eval.n_episodes=0", lambda t: ["eval", f"policy.path={_reach_checkpoint(t)}", "env=fetch",
                                             "env.task=FetchReach-v4", "eval.n_episodes=0"],
        2, "eval.n_episodes must be a positive integer; got '0'"),
    Row("eval output_dir= a user folder (lerobot-eval would replace its files)",
        lambda t: ["eval", f"policy.path={_reach_checkpoint(t)}", "env=fetch", "env.task=FetchReach-v4",
                   "eval.n_episodes=1", f"output_dir={_user_reports(t, 'u', 'eval_info.json')}"],
        2, "give another folder (output_dir=NEW_DIR)", untouched=["u"]),
    Row("dagger out= a user folder",
        lambda t: ["dagger", *TINY_DAGGER, f"out={_user_reports(t, 'u', 'learning_curve.png')}"],
        2, "refusing to write into", untouched=["u"]),
    Row("record seed=-1 names the seed", lambda t: _rec("seed=-1", f"root={t / 'r'}"),
        2, "seed must be >= 0 (episode j is reset with seed + j), got -1", absent=["r"]),
]  # fmt: skip


@pytest.mark.parametrize("row", ROWS, ids=[r.name for r in ROWS])
def test_bad_input_row(row: Row, tmp_path, capsys, monkeypatch):
    """The command exits with the row's code, its output names the problem, and no user file is lost."""
    monkeypatch.chdir(tmp_path)
    argv = row.argv(tmp_path)
    before = {rel: _contents(tmp_path / rel) for rel in row.untouched}
    code = main(argv)
    out, err = capsys.readouterr()
    message = out + err
    assert code == row.code, f"{argv}: exit {code}, output:\n{message}"
    assert row.phrase in message, f"{argv}: {row.phrase!r} not in:\n{message}"
    assert "Traceback" not in message and "theta1" not in message
    if code == 2:  # a usage error is one line of ours (libraries may warn on their own lines)
        ours = [line for line in err.splitlines() if line.startswith("lerobot ")]
        assert len(ours) == 1 and row.phrase in ours[0], err
    for rel in row.keep:
        assert (tmp_path / rel).exists(), f"{rel} was deleted"
    for rel in row.absent:
        assert not (tmp_path / rel).exists(), f"{rel} was written"
    for rel, files in before.items():
        assert files and _contents(tmp_path / rel) == files, f"{rel}: the user's files changed"
    assert not list(tmp_path.glob("**/.*.partial-*")), "a half-written dataset was left behind"


# ----------------------------------------------------------------------------------------------------------------
# API rows: the shared pieces, where the command would have to run a whole job first.


def test_record_overwrite_replaces_a_dataset_it_wrote(tmp_path, capsys):
    """overwrite=true still replaces what record-demos wrote (the refusal is not a blanket one)."""
    root = tmp_path / "demos"
    assert main(_rec(f"root={root}", "repo_id=local/demos")) == 0
    first = json.loads((root / "meta" / "info.json").read_text())["total_episodes"]
    assert main(_rec(f"root={root}", "repo_id=local/demos", "overwrite=true", "episodes=2")) == 0
    assert (first, json.loads((root / "meta" / "info.json").read_text())["total_episodes"]) == (1, 2)
    assert not list(tmp_path.glob(".demos.*")), "the previous dataset's copy was left behind"
    capsys.readouterr()


def test_safe_remove_output_removes_a_marked_run_and_refuses_the_rest(tmp_path):
    run = tmp_path / "run"
    mark_run(run, "demo")
    (run / "report.md").write_text("r")
    safe_remove_output(run, "run")
    assert not run.exists() and not list(tmp_path.iterdir())

    user = _user_folder(tmp_path)
    link = tmp_path / "link"
    link.symlink_to(user)
    for path, kind, reason in [
        (user, "run", "no .lerobot_embodied_run.json marker"),
        (user, "dataset", "not a LeRobotDataset"),
        (link, "dataset", "is a symlink"),
    ]:
        with pytest.raises(ValueError, match=reason):
            safe_remove_output(path, kind)
    assert (user / "thesis.txt").read_text() == "x"
    empty = tmp_path / "empty"
    empty.mkdir()
    safe_remove_output(empty, "dataset")  # nothing to lose
    assert not empty.exists()


def test_push_rewrites_a_corrupt_blob_and_verify_then_passes(tmp_path, capsys):
    files = _push_tiny_policy(tmp_path)
    _corrupt("org/tiny", "model.safetensors")
    assert hub.verify_revision("org/tiny")
    hub.push_folder(files, "org/tiny", message="again")  # same content: the bad blob is rewritten
    assert all(not problems for *_, problems in hub.verify_cache())
    assert main(["hub", "verify"]) == 0
    assert "2 revisions checked, 0 corrupt" in capsys.readouterr().out
    assert main(["pull", "org/tiny"]) == 0


def _changed(**changes):
    """The tiny DAgger config with fields changed (``task`` is the env's, ``horizon`` the learner's)."""
    import copy
    import dataclasses

    cfg = copy.deepcopy(_tiny_dagger_config())
    if "task" in changes:
        cfg.env = dataclasses.replace(cfg.env, task=changes.pop("task"))
    if "horizon" in changes:
        cfg.policy.learner.horizon = changes.pop("horizon")
    return dataclasses.replace(cfg, **changes)


@pytest.mark.parametrize(
    ("changes", "phrase"),
    [
        ({"episodes_per_round": 3}, "episodes_per_round: 2 recorded, 3 now"),
        ({"seed": 1}, "seed: 0 recorded, 1 now"),
        ({"seed": 1, "beta": "exp:0.5"}, "beta: 'constant:0.5' recorded, 'exp:0.5' now; eval_seed: 1000000"),
        ({"eval_episodes": 5}, "eval_episodes: 2 recorded, 5 now"),
        ({"task": "FetchPush-v4"}, "env.task: 'FetchReach-v4' recorded, 'FetchPush-v4' now"),
        ({"horizon": 16}, "learner.horizon: 8 recorded, 16 now"),
    ],
)
def test_dagger_resume_with_other_run_arguments_is_refused(changes, phrase, tmp_path):
    from lerobot_embodied.dagger.config import DaggerRunError
    from lerobot_embodied.dagger.runfile import check_resume

    out = _dagger_run_on_disk(tmp_path)
    before = (out / "rounds.json").read_text()
    with pytest.raises(DaggerRunError, match="holds a different DAgger run") as err:
        check_resume(_changed(**changes), out / "rounds.json")
    assert phrase in str(err.value) and "\n" not in str(err.value)
    assert (out / "rounds.json").read_text() == before  # round 0's config is never rewritten


def test_dagger_resume_identity_accepts_the_same_run_and_more_rounds(tmp_path):
    from lerobot_embodied.dagger.config import DaggerRunError
    from lerobot_embodied.dagger.runfile import check_resume

    out = _dagger_run_on_disk(tmp_path)
    recorded = json.loads((out / "rounds.json").read_text())["config"]
    for cfg in (_changed(), _changed(rounds=3), _changed(device="cpu", n_envs=2, num_workers=1)):
        assert check_resume(cfg, out / "rounds.json") == recorded
    (out / "rounds.json").write_text(
        json.dumps({"config": {**recorded, "beta": "linear"}, "rounds": [{"round": 0, "beta": 1.0},
                                                                          {"round": 1, "beta": 0.0}]})
    )  # fmt: skip
    with pytest.raises(DaggerRunError, match=r"gives round 1 beta 0\.5, but it ran with 0"):
        check_resume(_changed(beta="linear", rounds=2), out / "rounds.json")
    (out / "rounds.json").write_text('{"rounds": [')  # torn
    with pytest.raises(DaggerRunError, match=r"not a readable rounds\.json"):
        check_resume(_changed(), out / "rounds.json")


def test_rounds_json_stays_strict_json(tmp_path):
    """A non-finite number (a round with no new rollouts) is written as null, never as NaN."""
    from lerobot_embodied.durable import atomic_write_json

    path = tmp_path / "rounds.json"
    atomic_write_json(path, {"rounds": [{"rollout_success_rate": float("nan"), "x": [float("inf"), 1.0]}]})

    def refuse(token):
        raise AssertionError(f"non-JSON constant {token} in rounds.json")

    data = json.loads(path.read_text(), parse_constant=refuse)
    assert data == {"rounds": [{"rollout_success_rate": None, "x": [None, 1.0]}]}


def test_orphans_are_never_revisions_and_gc_spares_a_live_push(tmp_path, capsys):
    """An orphan snapshot (a push killed before its record) is not listed, not resolved by a short commit, and
    ``gc`` leaves a staging folder whose writer is alive (this process) with everything it may still reference."""
    from lerobot_embodied.durable import work_name

    _push_tiny_policy(tmp_path)
    folder = tmp_path / "hub" / "models--org--tiny"
    orphan = folder / "snapshots" / ("f" * 40)
    orphan.mkdir()
    _aged(orphan)
    ghost = tmp_path / "hub" / "models--org--ghost" / "snapshots" / ("e" * 40)
    ghost.mkdir(parents=True)
    assert main(["hub", "ls"]) == 0
    listing = capsys.readouterr().out
    assert "org/tiny" in listing and "org/ghost" not in listing
    with pytest.raises(hub.HubError, match="Unknown revision 'fff'"):
        hub.resolve_revision("org/tiny", "fff")
    live = folder / f".{work_name('staging')}x"
    live.mkdir()
    assert hub.gc_repo(folder) == []  # a push in flight: its staging, orphan-to-be and blobs stay
    assert live.is_dir() and orphan.is_dir()
    live.rmdir()
    assert hub.gc_repo(folder) == [orphan]
    assert hub.resolve_revision("org/tiny").is_dir() and not hub.verify_revision("org/tiny")


def test_exact_unconditional_tests_stop_at_the_documented_size(monkeypatch):
    """At ``n_a * n_b <= EXACT_UNCONDITIONAL_MAX`` Barnard and Boschloo run; one trial above, they are skipped, the
    reason is in the JSON (paired comparisons too)."""
    from lerobot_embodied_eval import two_arm

    monkeypatch.setattr(two_arm, "EXACT_UNCONDITIONAL_MAX", 100)
    at = two_arm.compare_independent(5, 10, 2, 10)
    above = two_arm.compare_independent(5, 10, 2, 11)
    assert {"barnard", "boschloo"} <= set(at.tests) and at.skipped is None
    assert set(above.tests) == {"z", "fisher"} and "10 x 11 trials" in above.to_dict()["tests_skipped"]
    paired = two_arm.compare_paired(two_arm.PairedCounts(3, 4, 1, 3))  # n = 11: 121 > 100
    assert set(paired.tests) == {"mcnemar", "z", "fisher"} and paired.skipped


def test_eval_backend_falls_back_from_an_unavailable_device(tmp_path, capsys, caplog):
    """Issue 35: `lerobot eval backend=serial policy.device=cuda` on a machine without CUDA warns and evaluates on
    the CPU, as plain `lerobot eval` does (LeRobot's ``PreTrainedConfig``), instead of "Found no NVIDIA driver"."""
    import torch

    if torch.cuda.is_available():
        pytest.skip("needs a machine without CUDA")
    out = tmp_path / "e"
    argv = ["eval", "backend=serial", f"policy.path={_reach_checkpoint(tmp_path)}", "env=fetch",
            "env.task=FetchReach-v4", "eval.n_episodes=1", "policy.device=cuda", f"output_dir={out}"]  # fmt: skip
    with caplog.at_level("WARNING"):
        assert main(argv) == 0, capsys.readouterr().err
    assert "Device 'cuda' is not available. Switching to 'cpu'." in caplog.text
    assert json.loads((out / "summary.json").read_text())["n_episodes"] == 1
    capsys.readouterr()


def test_lerobot_errors_about_user_input_become_one_line_with_the_fix():
    """The handler's fallback for LeRobot's own errors (the commands check most of them first): lerobot-train's
    FileExistsError names resume=true, a FileNotFoundError names the missing file, a ValueError from LeRobot's
    argument checks is one line; a ValueError from anywhere else stays a traceback (a bug)."""
    from lerobot.utils.device_utils import is_torch_device_available

    from lerobot_embodied.errors import user_error_message

    exists = FileExistsError(
        "Output directory /r/o already exists and resume is False. Please change your output"
    )
    assert user_error_message(exists, ["output_dir=/r/o"]).startswith(
        "output_dir /r/o already exists: pass resume=true to continue the run in it, or give a new output_dir="
    )
    missing = user_error_message(FileNotFoundError("config.json not found in /r/p"), ["policy.path=/r/p"])
    assert missing.startswith(
        "config.json not found in /r/p: a policy folder holds config.json and model.safe"
    )
    other = user_error_message(FileNotFoundError("No such file: /r/d/meta/tasks.parquet"), [])
    assert other.endswith("check the path")
    with pytest.raises(ValueError) as lerobot_check:
        is_torch_device_available("tpu")
    assert "change the value it names" in user_error_message(lerobot_check.value, ["policy.device=tpu"])
    with pytest.raises(ValueError) as elsewhere:
        int("x")
    assert user_error_message(elsewhere.value, []) is None


def test_ctrl_c_is_one_line_naming_how_to_resume(monkeypatch, capsys):
    """SIGINT of `lerobot train` (a KeyboardInterrupt in the process) ends with one line and exit 130, naming
    resume=true (a SIGKILLed or interrupted run resumes from its last checkpoint; see docs/commands.md)."""
    from lerobot_embodied import cli

    def interrupted(tokens):
        raise KeyboardInterrupt

    monkeypatch.setitem(cli.COMMANDS, "train", interrupted)
    assert main(["train", "policy=mlp"]) == 130
    err = capsys.readouterr().err
    assert err.strip() == (
        "lerobot train: interrupted; rerun with resume=true to continue from the last checkpoint (save_freq=)"
    )


def test_train_resume_finds_the_last_checkpoint_and_an_empty_output_dir_is_used(tmp_path):
    """`lerobot train ... output_dir=OUT resume=true` (after a SIGKILL or Ctrl-C) resumes OUT's last checkpoint
    without config_path=; an empty OUT is fine (lerobot-train alone refuses any existing folder)."""
    from lerobot_embodied.commands.train import train_output

    last = tmp_path / "o" / "checkpoints" / "last" / "pretrained_model"
    last.mkdir(parents=True)
    (last / "train_config.json").write_text("{}")
    flags = [f"--output_dir={tmp_path / 'o'}", "--resume=true"]
    assert train_output(flags) == [*flags, f"--config_path={last / 'train_config.json'}"]
    given = [*flags, "--config_path=elsewhere.json"]
    assert train_output(given) == given
    (tmp_path / "empty").mkdir()
    assert train_output([f"--output_dir={tmp_path / 'empty'}"]) == [f"--output_dir={tmp_path / 'empty'}"]
    assert not (tmp_path / "empty").exists()


def test_record_and_train_into_a_read_only_parent_name_it_before_any_work(tmp_path, capsys):
    """A read-only output parent is named before the first episode or training step (lerobot-train alone trained
    first and failed at its first checkpoint). Root skips this test unless it drops CAP_DAC_OVERRIDE, e.g.
    ``setpriv --inh-caps=-dac_override --bounding-set=-dac_override python -m pytest ...``."""
    import os

    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("this process may write anywhere (root with CAP_DAC_OVERRIDE)")
        assert main(_rec(f"root={ro / 'demos'}")) == 2
        assert f"{ro} is not writable; give a root you can write to" in capsys.readouterr().err
        assert main(_train(tmp_path, f"output_dir={ro / 'run'}")) == 2
        assert f"{ro} is not writable; give a path you can write to" in capsys.readouterr().err
        assert not list(ro.iterdir())
    finally:
        ro.chmod(0o755)
