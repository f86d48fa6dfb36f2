"""The front door's error handler: what a user can get wrong by typing is one line, never a traceback.

:func:`user_error_message` turns an exception into ``<what> (<value>): <fix>``, or None for a bug (which
``lerobot`` shows as a traceback). ``--debug`` (or ``LEROBOT_EMBODIED_DEBUG=1``) shows the traceback instead.
"""

from __future__ import annotations

#: Keys whose value is a path the user typed (the first missing one is what a Hub lookup error is about).
PATH_KEYS = (
    "policy.path",
    "dataset.root",
    "policy_a",
    "policy_b",
    "root",
    "out",
    "output_dir",
    "--eval-info",
)


#: Keys naming a folder the command writes (absent until it runs: never "the missing path" of a lookup error).
OUTPUT_KEYS = ("out", "output_dir")
#: Keys naming a folder the command reads (a file there is the mistake).
FOLDER_KEYS = ("policy.path", "dataset.root", "policy_a", "policy_b")
#: LeRobot modules whose ValueError is about the arguments it was given (its configs' validation, env and device
#: choice), not a bug: shown as one line.
LEROBOT_INPUT_CHECKS = ("lerobot.configs", "lerobot.envs.factory", "lerobot.utils.device_utils")


def debug_requested(argv: list[str]) -> tuple[list[str], bool]:
    """Take ``--debug`` out of ``argv``; debug is also on with ``LEROBOT_EMBODIED_DEBUG=1``."""
    import os

    rest = [a for a in argv if a != "--debug"]
    env = os.environ.get("LEROBOT_EMBODIED_DEBUG", "").lower() in ("1", "true", "yes")
    return rest, env or len(rest) != len(argv)


def _typed_paths(tokens: list[str]) -> list[tuple[str, str]]:
    """``(key, value)`` of every path-valued argument in ``tokens`` (``key=value`` or ``--key value``)."""
    out = []
    for i, tok in enumerate(tokens):
        key, sep, value = tok.lstrip("-").partition("=")
        if not sep and tok.startswith("--") and i + 1 < len(tokens):
            value = tokens[i + 1]
        typed_path = key in PATH_KEYS or f"--{key}" in PATH_KEYS or key.endswith((".path", ".root", "_path"))
        if typed_path and value:
            out.append((key, value))
    return out


def _malformed_json(tokens: list[str]) -> str | None:
    """The first typed ``.json`` file (or ``.json`` file directly inside a typed folder) that is not valid JSON."""
    import json
    from pathlib import Path

    for _, value in _typed_paths(tokens):
        path = Path(value)
        candidates = sorted(path.glob("*.json")) if path.is_dir() else [path]
        for f in candidates:
            if f.suffix == ".json" and f.is_file():
                try:
                    json.loads(f.read_text())
                except (ValueError, OSError):
                    return str(f)
    return None


def _draccus_key(e: BaseException) -> str | None:
    """The dotted key of the first draccus ``DecodingError`` in ``e``'s cause chain (``episodes``), if any."""
    import draccus.utils

    cur: BaseException | None = e
    for _ in range(32):
        if cur is None:
            return None
        if isinstance(cur, draccus.utils.DecodingError) and cur.key_path:
            return ".".join(map(str, cur.key_path))
        cur = cur.__cause__ or cur.__context__
    return None


def root_cause(e: BaseException) -> BaseException:
    """The innermost non-draccus exception draccus wrapped (``Couldn't instantiate class`` hides a config's
    ``__post_init__`` message in ``__cause__``); ``e`` itself when there is none."""
    import draccus.utils

    seen = set()
    cur: BaseException | None = e
    found = e
    while cur is not None and id(cur) not in seen:
        seen.add(id(cur))
        if not isinstance(cur, draccus.utils.DraccusException):
            found = cur
            break
        cur = cur.__cause__ or cur.__context__
    return found


def user_error_message(e: BaseException, tokens: list[str]) -> str | None:
    """The one-line ``<what> (<value>): <fix>`` for an error a user's input caused, or None for a bug.

    Known: the suite's own errors (``ValueError`` subclasses raised with a message for the user), draccus
    parsing errors (with a config's own ``__post_init__`` message when draccus wrapped one), Hugging Face Hub
    validation and offline errors (naming the typed path that is missing), malformed JSON, unreadable
    safetensors files, and ``OSError`` on a path.
    """
    import json

    import draccus.utils

    def one_line(text: object) -> str:
        return " ".join(str(text).split())

    if isinstance(e, draccus.utils.DraccusException):
        inner = root_cause(e)
        if inner is e:
            return f"invalid arguments ({one_line(e)}): see `lerobot <command> --help`"
        known = user_error_message(
            inner, tokens
        )  # a config's own check, a Hub error about a missing path, ...
        if known is not None:
            return known
        key = _draccus_key(e)
        what = f"invalid value for `{key}`" if key else "invalid configuration"
        return f"{what} ({one_line(inner)}): change the value it names"
    try:
        from huggingface_hub.errors import HFValidationError, LocalEntryNotFoundError, OfflineModeIsEnabled
    except ImportError:  # pragma: no cover - huggingface_hub is a LeRobot dependency
        hub_errors: tuple[type[BaseException], ...] = ()
    else:
        hub_errors = (HFValidationError, LocalEntryNotFoundError, OfflineModeIsEnabled)
    if hub_errors and isinstance(e, hub_errors):
        from pathlib import Path

        typed = [(k, v) for k, v in _typed_paths(tokens) if k not in OUTPUT_KEYS]
        files = [(k, v) for k, v in typed if k in FOLDER_KEYS and Path(v).is_file()]
        if files:
            key, value = files[0]
            return (
                f"{key} is a file, not a folder ({value}): give the folder it is in, or the folder you meant"
            )
        missing = [(k, v) for k, v in typed if not Path(v).exists()]
        if missing:
            key, value = missing[0]
            return (
                f"{key} does not exist ({value}): give an existing local folder, or an org/name pushed with "
                "`lerobot push` (see `lerobot hub ls`)"
            )
        return f"not found locally or on the Hub ({one_line(e)}): check the paths and repo ids you gave"
    if isinstance(e, json.JSONDecodeError):
        bad = _malformed_json(tokens)
        if bad is not None:
            return (
                f"malformed JSON in {bad} ({e.msg} at line {e.lineno}, column {e.colno}): the file is truncated "
                "or not JSON; rewrite it, or start again in a new folder"
            )
        return f"malformed JSON ({e.msg} at line {e.lineno}, column {e.colno}): the file is truncated or not JSON; rewrite it or give another"
    if type(e).__name__ == "SafetensorError":
        return f"unreadable model.safetensors ({one_line(e)}): the checkpoint is truncated or corrupt; save or push it again"
    if isinstance(e, FileExistsError) and not getattr(e, "filename", None):  # lerobot-train's own check
        out = next((v for k, v in _typed_paths(tokens) if k in OUTPUT_KEYS), None)
        where = f"output_dir {out} already exists" if out else one_line(e)
        return (
            f"{where}: pass resume=true to continue the run in it, or give a new output_dir=NEW_DIR "
            "(lerobot-train writes only into a new folder)"
        )
    if isinstance(e, FileNotFoundError) and not getattr(
        e, "filename", None
    ):  # LeRobot's "X not found in DIR"
        import re

        named = re.search(r"[\w.-]+\.(?:json|safetensors)\b", str(e))
        if named and named.group(0) in ("config.json", "model.safetensors"):
            return (
                f"{one_line(e)}: a policy folder holds config.json and model.safetensors (lerobot-train's "
                "checkpoints/last/pretrained_model); give such a folder, or save the checkpoint again"
            )
        return f"{one_line(e)}: check the path" + (
            f" (the missing file is {named.group(0)})" if named else ""
        )
    if isinstance(e, OSError) and getattr(e, "filename", None):
        fixes = {
            FileNotFoundError: "check the path",
            NotADirectoryError: "a part of the path is a file, not a folder; give a folder",
            IsADirectoryError: "it is a folder; give a file",
            FileExistsError: "it already exists; remove it or give another path",
            PermissionError: "give a path you can write to, or change its permissions",
        }
        fix = next((f for cls, f in fixes.items() if isinstance(e, cls)), "check the path")
        return f"{e.strerror or one_line(e)} ({e.filename}): {fix}"
    if _raised_by_suite(e):  # the suite's own checks (CompareError, DaggerRunError, a config's ValueError)
        return one_line(e)
    if isinstance(e, ValueError) and _raised_in(e, LEROBOT_INPUT_CHECKS):
        return f"{one_line(e)} (LeRobot's check of the arguments): change the value it names"
    return None


def _raised_in(e: BaseException, prefixes: tuple[str, ...]) -> bool:
    """Whether the innermost frame of ``e``'s traceback is in a module named ``prefixes*``."""
    tb = e.__traceback__
    if tb is None:
        return False
    while tb.tb_next is not None:
        tb = tb.tb_next
    return str(tb.tb_frame.f_globals.get("__name__", "")).startswith(prefixes)


SUITE_PACKAGES = ("lerobot_embodied", "lerobot_policy_", "lerobot_env_")


def _raised_by_suite(e: BaseException) -> bool:
    """Whether ``e`` is one of the suite's own error types, or a ``ValueError`` the suite's code raised."""
    if type(e).__module__.startswith(SUITE_PACKAGES) and isinstance(e, (ValueError, RuntimeError)):
        return True
    return isinstance(e, ValueError) and _raised_in(e, SUITE_PACKAGES)
