"""``lerobot push`` / ``lerobot pull`` / ``lerobot hub ls|rm``: the Hub-style local cache from the command line.

Usage::

    lerobot push OUTPUT_OR_CHECKPOINT_DIR org/name [--message M] [--eval-info eval_info.json]
    lerobot pull org/name [--revision R] [--to DIR]
    lerobot hub ls [org/name]
    lerobot hub rm org/name [--revision R]
    lerobot hub verify [org/name] [--repo-type model|dataset]

Every pull checks the snapshot's files against their sha256 blob names first (a mismatch is an error naming the
file); ``hub verify`` checks every revision in the cache and exits 1 when one is corrupt.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from lerobot_embodied import hub
from lerobot_embodied.args import CliError


def push_policy(
    src: str | Path, repo_id: str, *, message: str = "", eval_info: str | Path | None = None
) -> str:
    """Push a trained policy (with its processors, train config and a model card) as a new revision.

    Args:
        src: a lerobot-train ``output_dir``, a checkpoint folder, or a ``pretrained_model`` folder.
        repo_id: ``org/name``.
        message: the revision's message.
        eval_info: a lerobot-eval ``eval_info.json`` whose per-episode successes go into the card with intervals.

    Returns:
        The new revision's 40-hex commit.
    """
    from lerobot_embodied.cards import policy_card

    hub.validate_repo_id(repo_id)
    model_dir = hub.resolve_model_dir(src)
    files = hub._collect(model_dir, hub.MODEL_SUFFIXES)
    files.pop("README.md", None)  # replaced by the generated card
    info = _read_eval_info(eval_info) if eval_info else None
    card = policy_card(model_dir, repo_id, info)
    return hub.push_folder(files, repo_id, repo_type="model", message=message, extra={"README.md": card})


def _read_eval_info(path: str | Path) -> dict:
    """lerobot-eval's ``eval_info.json`` at ``path``, refused (naming the file) unless it has a ``per_task`` list."""
    info = json.loads(Path(path).read_text())
    if not isinstance(info, dict) or not isinstance(info.get("per_task"), list):
        raise hub.HubError(
            f"--eval-info {str(path)!r} has no `per_task` list: expected the eval_info.json lerobot-eval writes "
            "(per_task[i].metrics.successes); pass that file or leave --eval-info out."
        )
    return info


def push_tokenizer(src: str | Path, repo_id: str, *, message: str = "") -> str:
    """Push an action tokenizer folder (``tokenizer_config.json`` + safetensors, from ``lerobot tokenizer fit``).

    Load it back with ``load_tokenizer(pull(repo_id))`` (``lerobot_policy_tok_vla.tokenizers``). Returns the commit.
    """
    hub.validate_repo_id(repo_id)
    src = Path(src)
    cfg = json.loads((src / "tokenizer_config.json").read_text())
    files = hub._collect(src, hub.MODEL_SUFFIXES)
    files.pop("README.md", None)
    card = (
        "---\nlibrary_name: lerobot\ntags:\n- lerobot\n- lerobot-embodied\n- action-tokenizer\n"
        f"- {cfg.get('kind', 'tokenizer')}\n---\n\n# {repo_id}\n\nAn action tokenizer of kind `{cfg.get('kind')}` "
        "(lerobot-embodied). Load it offline with\n\n```python\nfrom lerobot_embodied.commands.hub import pull\n"
        "from lerobot_policy_tok_vla.tokenizers import load_tokenizer\n"
        f"tok = load_tokenizer(pull({repo_id!r}))\n```\n\nConfiguration:\n\n```json\n"
        f"{json.dumps(cfg.get('config', {}), indent=1)}\n```\n"
    )
    return hub.push_folder(files, repo_id, repo_type="model", message=message, extra={"README.md": card})


def pull(
    repo_id: str, *, revision: str | None = None, to: str | Path | None = None, repo_type: str = "model"
) -> Path:
    """Resolve ``repo_id`` at ``revision`` through ``huggingface_hub`` offline; copy it to ``to`` when given.

    Raises:
        HubError: an unknown repo or revision, or a file whose content does not match its sha256 blob name.
    """
    from huggingface_hub import snapshot_download

    snap = hub.ensure_verified(repo_id, revision, repo_type)
    path = Path(
        snapshot_download(
            repo_id,
            repo_type=repo_type,
            revision=snap.name,
            cache_dir=hub.cache_for(repo_type),
            local_files_only=True,
        )
    )
    if to is None:
        return path
    to = Path(to)
    if to.exists() and any(to.iterdir()):
        raise hub.HubError(f"--to {str(to)!r} exists and is not empty; choose an empty or new folder.")
    shutil.copytree(path, to, symlinks=False, dirs_exist_ok=True)
    return to


def _human(n: int) -> str:
    for unit in ("B", "KB", "MB", "GB"):
        if n < 1024 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return str(n)


class _Parser(argparse.ArgumentParser):
    """argparse for the positional ``push SRC ID`` / ``hub ls [ID]`` forms; a usage error is the front door's
    one error type (:class:`~lerobot_embodied.args.CliError`, one line, exit status 2) like every other command."""

    def error(self, message: str):
        raise CliError(f"{message}; see `{self.prog} --help`.")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="lerobot", description="Hub-style local cache for policies.")
    sub = p.add_subparsers(dest="cmd", required=True, parser_class=_Parser)
    push = sub.add_parser("push", help="push a trained policy (or a LeRobotDataset folder) as a new revision")
    push.add_argument(
        "src",
        help="lerobot-train output_dir, checkpoint or pretrained_model folder; or a dataset root (meta/)",
    )
    push.add_argument("repo_id", help="org/name")
    push.add_argument("--message", "-m", default="", help="revision message")
    push.add_argument("--eval-info", default=None, help="lerobot-eval eval_info.json to report in the card")
    pl = sub.add_parser("pull", help="resolve a pushed policy offline (optionally copy it)")
    pl.add_argument("repo_id")
    pl.add_argument("--revision", default=None, help="ref name or (short) commit; default main")
    pl.add_argument("--to", default=None, help="copy the snapshot's files into this folder")
    pl.add_argument("--repo-type", default="model", choices=hub.REPO_TYPES)
    ls = sub.add_parser("ls", help="list repos, or one repo's revisions")
    ls.add_argument("repo_id", nargs="?")
    ls.add_argument("--repo-type", default="model", choices=hub.REPO_TYPES)
    rm = sub.add_parser("rm", help="delete a repo or one revision")
    rm.add_argument("repo_id")
    rm.add_argument("--revision", default=None)
    rm.add_argument("--repo-type", default="model", choices=hub.REPO_TYPES)
    vf = sub.add_parser(
        "verify", help="check every blob of a repo (or of the whole cache) against its sha256"
    )
    vf.add_argument("repo_id", nargs="?")
    vf.add_argument("--repo-type", default=None, choices=hub.REPO_TYPES, help="default: both")
    gc = sub.add_parser(
        "gc", help="remove what killed pushes left: staging folders, orphan snapshots, unused blobs"
    )
    gc.add_argument("--repo-type", default=None, choices=hub.REPO_TYPES, help="default: both")
    return p


def run(argv: list[str]) -> int:
    """Run ``push``/``pull``/``ls``/``rm``/``verify`` with argv such as ``["push", "OUT", "org/name"]``."""
    args = _parser().parse_args(argv)
    if args.cmd == "push":
        if (Path(args.src) / "meta" / "info.json").is_file():
            commit = hub.push_dataset(args.src, args.repo_id, message=args.message)
            where = hub.repo_folder(args.repo_id, "dataset")
        elif (Path(args.src) / "tokenizer_config.json").is_file():
            commit = push_tokenizer(args.src, args.repo_id, message=args.message)
            where = hub.repo_folder(args.repo_id)
        else:
            commit = push_policy(args.src, args.repo_id, message=args.message, eval_info=args.eval_info)
            where = hub.repo_folder(args.repo_id)
        print(f"Pushed {args.repo_id} revision {commit} to {where}")
    elif args.cmd == "pull":
        print(pull(args.repo_id, revision=args.revision, to=args.to, repo_type=args.repo_type))
    elif args.cmd == "ls":
        if args.repo_id is None:
            for repo_type, repo_id in hub.list_repos():
                revs = hub.revisions(repo_id, repo_type)
                # only a killed first push's orphan snapshot: not a repo yet (`lerobot hub gc` removes it)
                if not revs:
                    continue
                main = hub.main_revision(repo_id, repo_type)  # refs/main's revision, not the newest one
                size = f"main {_human(main.size)}" if main is not None else "no main"
                print(f"{repo_type:8s} {repo_id:40s} {len(revs):3d} revisions  {size}")
        else:
            main_commit = hub.resolve_revision(args.repo_id, None, args.repo_type).name
            for r in hub.revisions(args.repo_id, args.repo_type):
                mark = "main" if r.commit == main_commit else ""
                print(f"{r.commit}  {_human(r.size):>9s}  {len(r.files):3d} files  {mark:4s}  {r.message}")
    elif args.cmd == "rm":
        kept = hub.remove(args.repo_id, args.revision, args.repo_type)
        print(f"Removed {args.repo_id}" + (f" revision {args.revision}" if args.revision else ""))
        if kept:
            print(
                f"kept {kept} unused blobs: a push of {args.repo_id} is in flight (`lerobot hub gc` removes them)"
            )
    elif args.cmd == "verify":
        return _verify(args.repo_id, args.repo_type)
    elif args.cmd == "gc":
        removed = hub.gc(args.repo_type)
        for path in removed:
            print(f"removed {path}")
        print(f"{len(removed)} leftovers of killed pushes removed")
    return 0


def _verify(repo_id: str | None, repo_type: str | None) -> int:
    """Print one line per revision (``ok`` or ``CORRUPT`` with its problems); 1 when any revision is corrupt."""
    results = hub.verify_cache(repo_id, repo_type)
    bad = 0
    for rtype, rid, commit, problems in results:
        if problems:
            bad += 1
            print(f"CORRUPT  {rtype:8s} {rid} {commit[:10]}: " + "; ".join(problems))
        else:
            print(f"ok       {rtype:8s} {rid} {commit[:10]}")
    print(
        f"{len(results)} revisions checked, {bad} corrupt"
        + (
            ": push the same files again to rewrite a bad blob, or `lerobot hub rm ID --revision R`."
            if bad
            else "."
        )
    )
    return 1 if bad else 0


def push_main(tokens: list[str]) -> int:
    """``lerobot push ...``."""
    return run(["push", *tokens])


def pull_main(tokens: list[str]) -> int:
    """``lerobot pull ...``."""
    return run(["pull", *tokens])


def hub_main(tokens: list[str]) -> int:
    """``lerobot hub ls|rm|verify|gc ...``."""
    if not tokens or tokens[0] not in ("ls", "rm", "verify", "gc"):
        raise hub.HubError(
            f"`lerobot hub` takes ls, rm, verify or gc, got {tokens[:1]}; e.g. `lerobot hub ls`."
        )
    return run(tokens)
