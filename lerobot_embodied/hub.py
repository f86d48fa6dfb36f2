"""A Hub-style local cache: push policies (and datasets) so ``from_pretrained("org/name")`` resolves them offline.

No installable local Hub server exists and ``huggingface_hub`` cannot upload to a local endpoint, so this module
writes the cache layout the Hub client reads (``$HF_HOME/hub``, or ``$HF_HUB_CACHE``)::

    models--ORG--NAME/
        blobs/<sha256>                    content-addressed file contents (as the Hub does for large files)
        snapshots/<commit>/<file>         relative symlinks into blobs/, one folder per revision
        refs/main                         the 40-hex commit of the newest revision, no trailing newline
        .lerobot_embodied/<commit>.json   our revision log: parent, message, time, files, size (not part of any snapshot)

Integrity: every blob is checked against its sha256 name on push (a bad existing blob is rewritten), on pull and
before ``lerobot eval`` / ``lerobot compare`` load a cached id (a mismatch is an error naming the file and the fix);
``lerobot hub verify [ID]`` checks the whole cache.

Crash safety: blobs are written to a temporary name and renamed; a snapshot is assembled in a hidden folder and
renamed into ``snapshots/`` when complete; ``refs/main`` is replaced atomically last. A push killed at any point
leaves the previous revision intact and ``refs/main`` pointing at it. Two concurrent pushes each land as their own
revision; the one that moves ``refs/main`` last is ``main``. What a killed push leaves (its ``.staging-<pid>-*``
folder, a snapshot with no revision record, blobs no revision uses) is never listed or resolved as a revision and is
removed by the next push of the same repo or by ``lerobot hub gc`` (:func:`gc`), never while its writer is alive.

Only safetensors, JSON and Markdown are written for models (plus Parquet/MP4/PNG/JSONL for datasets); anything
else, pickles included, is refused. Loading goes through ``huggingface_hub`` and LeRobot's own loaders, which read
JSON configs and safetensors weights: nothing in the cache is executed.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import tempfile
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

from lerobot_embodied.args import CliError
from lerobot_embodied.durable import (
    HUB_PAUSE_ENV,
    abandoned,
    atomic_write,
    atomic_write_text,
    live_writers,
    pause_point,
    remove_abandoned,
    work_name,
)

REPO_TYPES = ("model", "dataset")
MODEL_SUFFIXES = frozenset({".json", ".safetensors", ".md"})
DATASET_SUFFIXES = frozenset({".json", ".jsonl", ".parquet", ".mp4", ".png", ".md"})
_PART_RE = re.compile(r"^[A-Za-z0-9](?:[A-Za-z0-9._-]{0,94}[A-Za-z0-9_-])?$|^[A-Za-z0-9]$")
_COMMIT_RE = re.compile(r"^[0-9a-f]{40}$")


class HubError(CliError):
    """A push/pull/ls/rm request that cannot be carried out; the message names the value and the fix."""


@dataclass(frozen=True)
class Revision:
    """One pushed revision of a repo in the local cache."""

    commit: str
    parent: str | None
    message: str
    created: float  # unix time
    files: dict[str, str]  # path in repo -> sha256
    size: int  # bytes, sum of the files


def _hf_home() -> Path:
    home = os.environ.get("HF_HOME") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "huggingface"
    )
    return Path(home).expanduser()


def hub_cache() -> Path:
    """The Hub cache folder the ``huggingface_hub`` client reads now (``$HF_HUB_CACHE`` or ``$HF_HOME/hub``)."""
    if os.environ.get("HF_HUB_CACHE"):
        return Path(os.environ["HF_HUB_CACHE"]).expanduser()
    return _hf_home() / "hub"


def lerobot_home() -> Path:
    """LeRobot's dataset home (``$HF_LEROBOT_HOME``, default ``$HF_HOME/lerobot``), as LeRobot computes it."""
    if os.environ.get("HF_LEROBOT_HOME"):
        return Path(os.environ["HF_LEROBOT_HOME"]).expanduser()
    return _hf_home() / "lerobot"


def cache_for(repo_type: str) -> Path:
    """Where repos of ``repo_type`` live: models in the Hub cache, datasets in LeRobot's own revision-safe cache
    (``$HF_LEROBOT_HOME/hub``, the ``cache_dir`` LeRobotDataset passes to ``snapshot_download``)."""
    return hub_cache() if repo_type == "model" else lerobot_home() / "hub"


def validate_repo_id(repo_id: str) -> tuple[str, str]:
    """Check ``repo_id`` against the Hub's naming rules and return ``(org, name)``.

    Rules: exactly ``org/name``; each part 1-96 characters of letters, digits, ``-``, ``_``, ``.``, starting with a
    letter or digit, not ending with ``.``; no ``--`` or ``..`` (they would collide with or escape the cache
    layout); no ``.git`` suffix.

    Raises:
        HubError: naming the offending id and an example of a valid one.
    """
    example = "use the form org/name, e.g. local/fetch_push_act"
    if not isinstance(repo_id, str) or repo_id.count("/") != 1:
        raise HubError(f"Invalid repo id {repo_id!r}: {example}.")
    org, name = repo_id.split("/")
    for part in (org, name):
        if not _PART_RE.match(part) or "--" in part or ".." in part or part.endswith(".git"):
            raise HubError(
                f"Invalid repo id {repo_id!r}: part {part!r} must be 1-96 letters, digits, '-', '_' or '.', start "
                f"with a letter or digit, and contain no '--' or '..'; {example}."
            )
    return org, name


def repo_folder(repo_id: str, repo_type: str = "model") -> Path:
    """The cache folder of ``repo_id`` (validated), e.g. ``$HF_HOME/hub/models--org--name``."""
    if repo_type not in REPO_TYPES:
        raise HubError(f"Unknown repo type {repo_type!r}; use one of {', '.join(REPO_TYPES)}.")
    org, name = validate_repo_id(repo_id)
    cache = cache_for(repo_type).resolve()
    folder = (cache / f"{repo_type}s--{org}--{name}").resolve()
    if folder.parent != cache:  # defence in depth: the id rules above already forbid escaping
        raise HubError(f"Repo id {repo_id!r} resolves outside the cache {cache}.")
    return folder


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def resolve_model_dir(src: str | Path) -> Path:
    """The ``pretrained_model`` folder inside a lerobot-train output dir, a checkpoint dir, or that folder itself."""
    src = Path(src)
    for cand in (src, src / "pretrained_model", src / "checkpoints" / "last" / "pretrained_model"):
        if (cand / "config.json").is_file() and (cand / "model.safetensors").is_file():
            return cand
    raise HubError(
        f"No policy found at {str(src)!r}: expected a folder with config.json and model.safetensors, a checkpoint "
        f"folder with pretrained_model/, or a lerobot-train output_dir with checkpoints/last/."
    )


def _collect(folder: Path, suffixes: frozenset[str]) -> dict[str, Path]:
    files: dict[str, Path] = {}
    refused = []
    for p in sorted(folder.rglob("*")):
        if p.is_dir() or any(part.startswith(".") for part in p.relative_to(folder).parts):
            continue
        rel = p.relative_to(folder).as_posix()
        if p.suffix.lower() in suffixes:
            files[rel] = p
        else:
            refused.append(rel)
    if refused:
        raise HubError(
            f"Refusing to push {refused[:5]} from {str(folder)!r}: only {sorted(suffixes)} files are pushed "
            f"(never pickles). Remove them or push the folder that holds only the policy."
        )
    if not files:
        raise HubError(f"Nothing to push in {str(folder)!r}.")
    return files


def _current_ref(folder: Path, ref: str = "main") -> str | None:
    path = folder / "refs" / ref
    return path.read_text().strip() if path.is_file() else None


def push_folder(
    files: dict[str, Path],
    repo_id: str,
    *,
    repo_type: str = "model",
    message: str = "",
    extra: dict | None = None,
    refs: tuple[str, ...] = ("main",),
) -> str:
    """Write ``files`` (path in repo -> local file) as a new revision of ``repo_id`` and move ``refs`` to it.

    ``extra`` maps path in repo -> text content (e.g. a generated README.md). Returns the new 40-hex commit.
    """
    folder = repo_folder(repo_id, repo_type)
    (folder / "blobs").mkdir(parents=True, exist_ok=True)
    (folder / "snapshots").mkdir(exist_ok=True)
    gc_repo(folder)  # what a killed push of this repo left behind
    staging = Path(tempfile.mkdtemp(dir=folder, prefix="." + work_name("staging")))
    try:
        sources: dict[str, Path] = dict(files)
        for rel, text in (extra or {}).items():
            p = staging / "extra" / rel
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_text(text, encoding="utf-8")
            sources[rel] = p
        digests: dict[str, str] = {}
        size = 0
        for rel, src in sorted(sources.items()):
            digest = _sha256(src)
            digests[rel] = digest
            size += src.stat().st_size
            blob = folder / "blobs" / digest
            if not blob.is_file() or _sha256(blob) != digest:  # absent, or corrupt/truncated: (re)write it
                atomic_write(blob, lambda p, src=src: shutil.copyfile(src, p), tmp=staging / f"blob-{digest}")
        pause_point("blobs", HUB_PAUSE_ENV)  # crash tests: LEROBOT_EMBODIED_HUB_PAUSE=blobs
        parent = _current_ref(folder)
        payload = json.dumps(
            {"parent": parent, "files": digests, "message": message, "nonce": uuid.uuid4().hex}
        )
        commit = hashlib.sha1(payload.encode()).hexdigest()
        snap_tmp = staging / "snapshot"
        for rel, digest in digests.items():
            link = snap_tmp / rel
            link.parent.mkdir(parents=True, exist_ok=True)
            depth = len(Path(rel).parts) + 1  # snapshots/<commit>/<rel...>
            os.symlink(os.path.join(*([".."] * depth), "blobs", digest), link)
        os.rename(snap_tmp, folder / "snapshots" / commit)
        pause_point("snapshot", HUB_PAUSE_ENV)
        rev = Revision(commit, parent, message, time.time(), digests, size)
        atomic_write_text(folder / ".lerobot_embodied" / f"{commit}.json", json.dumps(rev.__dict__, indent=1))
        for ref in refs:
            atomic_write_text(
                folder / "refs" / ref, commit
            )  # no trailing newline: the client needs exactly this
        return commit
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def orphan_snapshots(folder: Path) -> list[str]:
    """Commits under ``folder/snapshots`` with no revision record: a push killed between renaming its snapshot
    into place and writing its record (never a revision: ``refs`` never pointed at it)."""
    snaps = folder / "snapshots"
    if not snaps.is_dir():
        return []
    return sorted(
        p.name
        for p in snaps.iterdir()
        if _COMMIT_RE.match(p.name) and not (folder / ".lerobot_embodied" / f"{p.name}.json").is_file()
    )


def gc_repo(folder: Path) -> list[Path]:
    """Remove what killed pushes left in one repo folder; returns the removed paths.

    ``.staging-*`` and ``.trash-*`` folders with no live writer go always. Orphan snapshots and the blobs no
    revision uses go only while no push of this repo is in flight (its staging folder alive): an in-flight push's
    new blobs and snapshot are unreferenced until it writes its record.
    """
    removed = remove_abandoned(folder, ".staging-") + remove_abandoned(folder, ".trash-")
    if not (folder / "snapshots").is_dir() or live_writers(folder, ".staging-"):
        return removed
    for commit in orphan_snapshots(folder):
        snap = folder / "snapshots" / commit
        if abandoned(snap, ""):  # older than this process
            shutil.rmtree(snap, ignore_errors=True)
            removed.append(snap)
    used = {d for meta in (folder / ".lerobot_embodied").glob("*.json") for d in _record_files(meta)}
    for blob in sorted((folder / "blobs").iterdir()) if (folder / "blobs").is_dir() else []:
        if blob.name not in used and abandoned(blob, ""):
            blob.unlink(missing_ok=True)
            removed.append(blob)
    return removed


def _record_files(meta: Path) -> list[str]:
    try:
        return list(json.loads(meta.read_text()).get("files", {}).values())
    except (ValueError, OSError):  # an unreadable record: keep every blob (nothing is deleted on a guess)
        return [p.name for p in (meta.parent.parent / "blobs").iterdir()]


def gc(repo_type: str | None = None) -> list[Path]:
    """Remove the leftovers of killed pushes (see :func:`gc_repo`) in every repo of the cache, and repo folders a
    killed ``hub rm`` left (``.trash-*``); returns the removed paths."""
    removed = []
    for kind in REPO_TYPES:
        if repo_type in (None, kind):
            removed += remove_abandoned(cache_for(kind), ".trash-")
    for kind, repo_id in list_repos():
        if repo_type in (None, kind):
            removed += gc_repo(repo_folder(repo_id, kind))
    return removed


def revisions(repo_id: str, repo_type: str = "model") -> list[Revision]:
    """Every complete revision of ``repo_id``, oldest first."""
    folder = repo_folder(repo_id, repo_type)
    out = []
    for meta in (folder / ".lerobot_embodied").glob("*.json"):
        data = json.loads(meta.read_text())
        if (folder / "snapshots" / data["commit"]).is_dir():
            out.append(Revision(**data))
    return sorted(out, key=lambda r: r.created)


def main_revision(repo_id: str, repo_type: str = "model") -> Revision | None:
    """The complete revision ``refs/main`` points at (``None`` when it points at none): not always the newest."""
    commit = _current_ref(repo_folder(repo_id, repo_type))
    return next((r for r in revisions(repo_id, repo_type) if r.commit == commit), None)


def list_repos() -> list[tuple[str, str]]:
    """``(repo_type, repo_id)`` of every repo in both caches: models (and tokenizers) in the Hub cache, datasets in
    LeRobot's (:func:`cache_for`; ``push_dataset`` writes there), models first, each sorted by folder name."""
    out = []
    for repo_type in REPO_TYPES:
        cache = cache_for(repo_type)
        prefix = f"{repo_type}s--"
        if cache.is_dir():
            for d in sorted(cache.iterdir()):
                if d.is_dir() and d.name.startswith(prefix) and d.name.count("--") == 2:
                    out.append((repo_type, "/".join(d.name[len(prefix) :].split("--"))))
    return out


def resolve_revision(repo_id: str, revision: str | None = None, repo_type: str = "model") -> Path:
    """The snapshot folder of ``revision`` (a ref name such as ``main``, or a full or unique short commit)."""
    folder = repo_folder(repo_id, repo_type)
    if not folder.is_dir():
        raise HubError(
            f"{repo_type} {repo_id!r} is not in the local cache {cache_for(repo_type)}; push it first."
        )
    revision = revision or "main"
    commit = _current_ref(folder, revision) if re.fullmatch(r"[\w.-]+", revision) else None
    if commit is None:
        orphans = set(orphan_snapshots(folder))
        matches = [
            p.name
            for p in (folder / "snapshots").iterdir()
            if p.name.startswith(revision) and p.name not in orphans
        ]
        if len(matches) != 1:
            known = ", ".join(r.commit[:10] for r in revisions(repo_id, repo_type)) or "none"
            raise HubError(f"Unknown revision {revision!r} of {repo_id!r}; known revisions: {known}.")
        commit = matches[0]
    if not _COMMIT_RE.match(commit) or not (folder / "snapshots" / commit).is_dir():
        raise HubError(f"Revision {revision!r} of {repo_id!r} points at a missing snapshot {commit!r}.")
    return folder / "snapshots" / commit


def verify_snapshot(snapshot: Path, expected: dict[str, str] | None = None) -> list[str]:
    """Check every file of a snapshot folder against its sha256 name; returns the problems (empty: all good).

    A file's expected digest is ``expected[path]`` (the revision log) when given, else the name of the blob its
    symlink points at. Problems read ``"<path>: <what>"`` (a missing blob or link, content that hashes to another
    digest: a flipped byte or a truncated write).
    """
    problems = []
    present = {p.relative_to(snapshot).as_posix(): p for p in snapshot.rglob("*") if not p.is_dir()}
    for rel in sorted(set(present) | set(expected or {})):
        path = present.get(rel)
        digest = (expected or {}).get(rel)
        if path is None:
            problems.append(f"{rel}: missing from the snapshot")
            continue
        if digest is None and path.is_symlink():
            digest = Path(os.readlink(path)).name
        if not path.exists():
            problems.append(f"{rel}: its blob {digest[:12] if digest else '?'} is missing")
            continue
        if digest is None or not re.fullmatch(r"[0-9a-f]{64}", digest):
            continue  # not content-addressed (written by another tool): nothing to check against
        actual = _sha256(path)
        if actual != digest:
            problems.append(
                f"{rel}: content hashes to {actual[:12]}, not to its blob name {digest[:12]} "
                f"(corrupt or truncated, {path.stat().st_size} bytes)"
            )
    return problems


def verify_revision(repo_id: str, revision: str | None = None, repo_type: str = "model") -> list[str]:
    """The problems of one revision of ``repo_id`` (see :func:`verify_snapshot`); empty when every blob matches."""
    snap = resolve_revision(repo_id, revision, repo_type)
    log = repo_folder(repo_id, repo_type) / ".lerobot_embodied" / f"{snap.name}.json"
    expected = None
    if log.is_file():
        try:
            expected = json.loads(log.read_text())["files"]
        except (ValueError, KeyError, TypeError):
            expected = None  # an unreadable log: fall back to the blob names
    return verify_snapshot(snap, expected)


def ensure_verified(repo_id: str, revision: str | None = None, repo_type: str = "model") -> Path:
    """The snapshot folder of ``revision`` after checking its content; raises a one-line :class:`HubError` naming
    the first bad file and the fix when a blob does not match its sha256 name."""
    snap = resolve_revision(repo_id, revision, repo_type)
    problems = verify_revision(repo_id, snap.name, repo_type)
    if problems:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise HubError(
            f"{repo_type} {repo_id!r} revision {snap.name[:10]} is corrupt: {problems[0]}{more}. Push the same "
            f"files again (`lerobot push SRC {repo_id}` rewrites a bad blob) or remove it "
            f"(`lerobot hub rm {repo_id} --revision {snap.name[:10]}`); `lerobot hub verify` checks the whole cache."
        )
    return snap


def verify_cached_policy(spec: str | Path | None) -> None:
    """Before loading ``spec`` (a policy folder or a Hub id): when it names a model of the local cache, check its
    ``main`` revision with :func:`ensure_verified`. A local folder, or an id not in the cache, is left to the loader."""
    if spec is None or Path(spec).exists():
        return
    try:
        folder = repo_folder(str(spec), "model")
    except HubError:  # not a repo id: the loader reports it
        return
    if folder.is_dir() and (folder / "refs" / "main").is_file():
        ensure_verified(str(spec), None, "model")


def verify_cache(
    repo_id: str | None = None, repo_type: str | None = None
) -> list[tuple[str, str, str, list[str]]]:
    """Check every revision of ``repo_id`` (or of every repo in both caches); ``(repo_type, repo_id, commit,
    problems)`` per revision, oldest first within a repo."""
    types = (repo_type,) if repo_type else REPO_TYPES
    if repo_id is not None:
        targets = [(t, repo_id) for t in types if repo_folder(repo_id, t).is_dir()]
        if not targets:
            raise HubError(f"{repo_id!r} is not in the local cache {hub_cache()}; `lerobot hub ls` lists it.")
    else:
        targets = []
        for t in types:
            cache = cache_for(t)
            if cache.is_dir():
                for d in sorted(cache.iterdir()):
                    prefix = f"{t}s--"
                    if d.is_dir() and d.name.startswith(prefix) and d.name.count("--") == 2:
                        targets.append((t, "/".join(d.name[len(prefix) :].split("--"))))
    out = []
    for t, rid in targets:
        for rev in revisions(rid, t):
            out.append((t, rid, rev.commit, verify_revision(rid, rev.commit, t)))
    return out


def remove(repo_id: str, revision: str | None = None, repo_type: str = "model") -> int:
    """Delete a repo from the cache, or one revision of it (its blobs stay if another revision uses them).

    The same check as :func:`gc_repo`: while a push of the repo is in flight (its staging folder has a live
    writer), its new blobs are referenced by no record yet, so removing a revision keeps every unused blob (the
    next ``lerobot hub gc`` collects them) and removing the whole repo is refused. Returns the number of unused
    blobs kept that way.
    """
    folder = repo_folder(repo_id, repo_type)
    if not folder.is_dir():
        raise HubError(f"{repo_type} {repo_id!r} is not in the local cache {cache_for(repo_type)}.")
    pushing = live_writers(folder, ".staging-")
    if revision is None and pushing:
        raise HubError(
            f"a push of {repo_id!r} is in flight; removing the repo now would lose it. Retry `lerobot hub rm "
            f"{repo_id}` when the push has finished."
        )
    if revision is None:
        if repo_type == "dataset":
            home = lerobot_home() / repo_id
            if home.is_symlink():
                home.unlink()
        trash = folder.parent / f".trash-{folder.name}-{uuid.uuid4().hex[:8]}"
        os.rename(folder, trash)  # disappears atomically, then is deleted
        shutil.rmtree(trash, ignore_errors=True)
        return 0
    snap = resolve_revision(repo_id, revision, repo_type)
    commit = snap.name
    for ref in (folder / "refs").iterdir():
        if ref.read_text().strip() == commit:
            others = [r for r in revisions(repo_id, repo_type) if r.commit != commit]
            if others:
                atomic_write_text(ref, others[-1].commit)
            else:
                ref.unlink()
    (folder / ".lerobot_embodied" / f"{commit}.json").unlink(missing_ok=True)
    trash = folder / f".trash-{commit}"
    os.rename(snap, trash)
    shutil.rmtree(trash, ignore_errors=True)
    used = {d for r in revisions(repo_id, repo_type) for d in r.files.values()}
    unused = [blob for blob in (folder / "blobs").iterdir() if blob.name not in used]
    if pushing or live_writers(folder, ".staging-"):  # a push began meanwhile: its blobs are in `unused`
        return len(unused)
    for blob in unused:
        blob.unlink(missing_ok=True)
    return 0


def _point_dataset_home(repo_id: str, snapshot: Path) -> None:
    """Make ``$HF_LEROBOT_HOME/<repo_id>`` a symlink to ``snapshot`` (replaced atomically).

    LeRobotDataset(repo_id) with no root looks there first and, finding the metadata, loads offline; its Hub path
    would otherwise ask the Hub for the dataset's version tags, which fails offline.
    """
    org, name = validate_repo_id(repo_id)
    home = lerobot_home() / org / name
    home.parent.mkdir(parents=True, exist_ok=True)
    if home.exists() and not home.is_symlink():
        raise HubError(
            f"{str(home)!r} is a real folder (a local dataset?), not a pushed one; it was left as is. Move it away "
            f"to let LeRobotDataset({repo_id!r}) resolve the pushed revision."
        )
    tmp = home.parent / f".{name}.link-{uuid.uuid4().hex[:8]}"
    os.symlink(snapshot, tmp)
    os.replace(tmp, home)


def push_dataset(root: str | Path, repo_id: str, *, message: str = "") -> str:
    """Push a LeRobotDataset folder (meta/, data/, videos/) as a new revision of ``datasets--ORG--NAME``.

    Tags the revision with the dataset's codebase version (e.g. ``v3.0``) beside ``main``, as the Hub does, and
    points ``$HF_LEROBOT_HOME/<repo_id>`` at it so ``LeRobotDataset(repo_id)`` loads it offline. Returns the commit.
    """
    root = Path(root)
    info_path = root / "meta" / "info.json"
    if not info_path.is_file():
        raise HubError(
            f"No LeRobotDataset at {str(root)!r}: expected meta/info.json. Pass the dataset's root folder."
        )
    version = json.loads(info_path.read_text()).get("codebase_version", "v3.0")
    files = _collect(root, DATASET_SUFFIXES)
    commit = push_folder(files, repo_id, repo_type="dataset", message=message, refs=("main", version))
    _point_dataset_home(repo_id, repo_folder(repo_id, "dataset") / "snapshots" / commit)
    return commit
