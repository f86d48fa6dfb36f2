"""Translation of the front door's ``key=value`` arguments into LeRobot's draccus flags.

The ``lerobot`` command accepts the short form the design card uses::

    lerobot train policy=act env=fetch dataset.repo_id=local/fetch_push steps=200

and hands LeRobot's scripts exactly what they would get from ``lerobot-train``::

    --policy.type=act --env.type=fetch --dataset.repo_id=local/fetch_push --steps=200

Rules (one token at a time):

* ``policy=X`` / ``env=X`` (a *choice key*) becomes ``--policy.type=X`` / ``--env.type=X``;
* ``a.b=c`` becomes ``--a.b=c``;
* native ``--flags`` (and the value token after a ``--flag`` written without ``=``) pass through unchanged;
* anything else is an error that says what was expected.
"""

from __future__ import annotations

import contextlib
import re

#: Keys whose bare value names a registered choice (``policy=act`` means ``--policy.type=act``).
DEFAULT_CHOICE_KEYS: frozenset[str] = frozenset({"policy", "env"})

_KEY_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")


class CliError(ValueError):
    """A command-line argument the front door cannot use; the message says what to write instead."""


def translate_args(tokens: list[str], choice_keys: frozenset[str] = DEFAULT_CHOICE_KEYS) -> list[str]:
    """Translate front-door tokens into draccus flags.

    Args:
        tokens: the arguments after the subcommand, e.g. ``["policy=act", "steps=200", "--seed=3"]``.
        choice_keys: keys whose value is a registered type name (``policy=act`` -> ``--policy.type=act``).

    Returns:
        The flags for LeRobot's parser, in the same order, e.g. ``["--policy.type=act", "--steps=200", "--seed=3"]``.

    Raises:
        CliError: for a token that is neither ``key=value`` nor a ``--flag``, or a malformed key.
    """
    out: list[str] = []
    expecting_value = False
    for tok in tokens:
        if tok.startswith("-"):
            out.append(tok)
            # `--flag value` (draccus accepts it): the next bare token is this flag's value.
            expecting_value = tok.startswith("--") and "=" not in tok
            continue
        if expecting_value:
            out.append(tok)
            expecting_value = False
            continue
        if "=" not in tok:
            raise CliError(
                f"Malformed argument {tok!r}: expected key=value (e.g. steps=200, policy=act, "
                f"dataset.repo_id=local/fetch_push) or a native --flag (e.g. --steps=200)."
            )
        key, value = tok.split("=", 1)
        if not _KEY_RE.match(key):
            raise CliError(
                f"Malformed key {key!r} in {tok!r}: a key is dot-separated identifiers such as "
                f"`steps` or `policy.n_action_steps`."
            )
        if key in choice_keys:
            if not value:
                raise CliError(f"{key}= needs a type name, e.g. {key}=<type>; `lerobot info` lists them.")
            out.append(f"--{key}.type={value}")
        else:
            out.append(f"--{key}={value}")
    return out


def flag_value(flags: list[str], key: str) -> str | None:
    """The value of ``--key=value`` (or ``--key value``) in translated ``flags``; the last one wins; None if absent."""
    found: str | None = None
    for i, f in enumerate(flags):
        if f.startswith(f"--{key}="):
            found = f.split("=", 1)[1]
        elif f == f"--{key}" and i + 1 < len(flags):
            found = flags[i + 1]
    return found


def has_flag(flags: list[str], key: str) -> bool:
    """Whether ``--key`` is set in translated ``flags`` (with ``=value`` or as a separate token)."""
    return any(f == f"--{key}" or f.startswith(f"--{key}=") for f in flags)


# --------------------------------------------------------------------------------------------------------------------
# The one parser of the front door's own commands: key=value tokens -> a dataclass config, through draccus.
#
# Every `lerobot <command>` of this suite parses with `parse_config` (or hands LeRobot's own scripts the flags of
# `translate_args`, which LeRobot parses with draccus): so booleans are spelled true/false (also yes/no, on/off),
# lists [a,b], an empty optional null, and `lerobot <command> --help` is draccus's list of every key with its default.


def given_keys(tokens: list[str]) -> list[str]:
    """The keys the user wrote in ``key=value`` / ``--key=value`` tokens, in order (``["trials", "env.task"]``)."""
    return [key for key, _ in _flag_items(translate_args(tokens, frozenset()))]


def parse_config(cls: type, tokens: list[str], *, command: str, choice_keys: frozenset[str] = frozenset()):
    """Parse the front door's ``key=value`` tokens into the dataclass ``cls`` with draccus.

    Args:
        cls: the command's config dataclass; nested dataclasses are dotted keys (``env.task=...``) and a
            draccus choice field named in ``choice_keys`` takes its type bare (``env=fetch``).
        tokens: the arguments after the command, e.g. ``["trials=50", "sequential=true", "env=fetch"]``.
        command: the command as the user types it after ``lerobot`` (for messages), e.g. ``"compare"``.
        choice_keys: keys whose value is a registered type name (``env=fetch`` -> ``--env.type=fetch``).

    Returns:
        An instance of ``cls``.

    Raises:
        CliError: a malformed token, a key ``cls`` does not have (the message lists the valid ones), or a value of
            the wrong type (the message names the key, the value and how to spell it).
        SystemExit: for ``--help`` (prints every key with its default, exit status 0).
    """
    return parse_flags(cls, translate_args(tokens, choice_keys), command=command)


def _flag_items(flags: list[str]) -> list[tuple[str, str]]:
    """``(key, value)`` of every ``--key=value`` / ``--key value`` flag, in order."""
    out = []
    for i, f in enumerate(flags):
        if not f.startswith("--"):
            continue
        key, eq, value = f[2:].partition("=")
        if not eq and i + 1 < len(flags) and not flags[i + 1].startswith("-"):
            value = flags[i + 1]
        out.append((key, value))
    return out


def parse_flags(cls: type, flags: list[str], *, command: str):
    """:func:`parse_config` after translation: draccus ``--key=value`` flags into the dataclass ``cls``.

    Commands that adjust the translated flags first (``record-demos``, ``dagger``) call this directly, so every
    command shares the key check, the value messages and ``--help``.
    """
    import dataclasses

    import draccus
    import draccus.utils

    if any(f in ("-h", "--help") for f in flags):
        rest = [f for f in flags if f not in ("-h", "--help")]
        try:
            defaults = draccus.parse(cls, args=rest)  # the choices the flags name (env=fetch) show their keys
        except (Exception, SystemExit):  # required keys not given: each field's own default
            defaults = None
        print(f"usage: lerobot {command} key=value ...\n\noptions (each key=its default):")
        print(config_help(cls, defaults))
        raise SystemExit(0)
    items = _flag_items(flags)
    fields = {f.name for f in dataclasses.fields(cls)}
    for key, _ in items:
        if key.split(".", 1)[0] not in fields:
            raise CliError(
                f"unknown option {key!r} for `lerobot {command}`; its options are {', '.join(sorted(fields))} "
                f"(`lerobot {command} --help` lists them with their defaults)."
            )
    try:
        return draccus.parse(cls, args=_quote_strings(cls, flags))
    except draccus.utils.DecodingError as e:
        inner = _wrapped_user_error(e)
        if inner is not None:  # a config's own __post_init__ check, which names the value and the fix
            raise inner from None
        path = [str(p) for p in e.key_path or ()]
        given = dict(items)
        while len(path) > 1 and ".".join(path) not in given:  # `xs.1` (a list item): the user wrote `xs=...`
            path.pop()
        key = ".".join(path)
        reason = " ".join(str(e.message).split())
        raise CliError(
            f"{key}={given.get(key, '?')!r}: {reason}; write booleans true/false, lists [a,b], an empty optional "
            f"null (`lerobot {command} --help` lists the keys and their defaults)."
        ) from None
    except draccus.utils.DraccusException as e:
        inner = _wrapped_user_error(e)
        if inner is None:
            raise
        raise inner from None


def _field_type(cls: type, path: list[str], flags: list[str]):
    """The annotated type of the dotted field ``path`` of the dataclass ``cls``, or None when it is not known.

    A draccus choice field (``env``) resolves to the class its ``--env.type=NAME`` flag names.
    """
    import dataclasses
    import typing

    prefix: list[str] = []
    current: object = cls
    for name in path:
        if not (isinstance(current, type) and dataclasses.is_dataclass(current)):
            return None
        try:
            hints = typing.get_type_hints(current)
        except Exception:  # an annotation that does not resolve here: leave the value to draccus
            return None
        if name not in hints:
            return None
        current = hints[name]
        prefix.append(name)
        args = [a for a in typing.get_args(current) if a is not type(None)]
        if typing.get_origin(current) in (typing.Union, getattr(__import__("types"), "UnionType", None)):
            current = args[0] if len(args) == 1 else current
        if isinstance(current, type) and hasattr(current, "get_choice_class"):
            chosen = flag_value(flags, ".".join([*prefix, "type"]))
            if chosen is None:
                return None
            try:
                current = current.get_choice_class(chosen)
            except Exception:  # an unknown type: draccus names it
                return None
    return current


def _quote_strings(cls: type, flags: list[str]) -> list[str]:
    """``flags`` with every value of a ``str`` field quoted, so draccus's YAML reading keeps it as written.

    Unquoted, YAML turns ``out=on`` into ``"True"`` and ``episodes=1:30`` into ``"90"`` (a base-60 integer);
    ``null`` still means None for an optional string.
    """
    import typing

    out = []
    for f in flags:
        key, eq, value = f[2:].partition("=") if f.startswith("--") else ("", "", "")
        hint = _field_type(cls, key.split("."), flags) if eq and key != "type" else None
        plain = [a for a in typing.get_args(hint) if a is not type(None)] if hint is not None else []
        is_str = hint is str or plain == [str]
        if is_str and value not in ("null", "~") and not value.startswith(("'", '"')):
            f = f"--{key}='" + value.replace("'", "''") + "'"
        out.append(f)
    return out


def _wrapped_user_error(e: BaseException) -> ValueError | None:
    """The ``ValueError`` (a config's ``__post_init__`` check, e.g. a :class:`CliError`) that draccus wrapped."""
    import draccus.utils

    seen: set[int] = set()
    cur: BaseException | None = e
    while cur is not None and id(cur) not in seen:
        seen.add(id(cur))
        if isinstance(cur, ValueError) and not isinstance(cur, draccus.utils.DraccusException):
            tb = cur.__traceback__
            while tb is not None and tb.tb_next is not None:
                tb = tb.tb_next
            raiser = str(tb.tb_frame.f_globals.get("__name__", "")) if tb is not None else ""
            # draccus's own decoding (int("x")) is not a check; a config's __post_init__ (or what it calls) is
            if not raiser.startswith(("draccus", "builtins")) and tb is not None and "decoding" not in raiser:
                return cur
        cur = cur.__cause__ or cur.__context__
    return None


def spell(value: object) -> str:
    """A value as the front door spells it: ``true``/``false``, ``null``, ``[a,b]``, strings bare."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(spell(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ",".join(f"{k}:{spell(v)}" for k, v in value.items()) + "}"
    return str(value)


def config_help(cls: type, defaults: object | None = None, prefix: str = "") -> str:
    """Every key of the dataclass ``cls`` (nested ones dotted) with its default and the comment above it.

    One line per key: ``  key=default  comment``; a key without a default says ``(required)``.
    """
    import dataclasses

    from draccus.wrappers.docstring import get_attribute_docstring

    lines = []
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        if defaults is not None:
            value = getattr(defaults, f.name)
        elif f.default is not dataclasses.MISSING:
            value = f.default
        elif f.default_factory is not dataclasses.MISSING:
            value = f.default_factory()
        else:
            value = dataclasses.MISSING
        key = prefix + f.name
        if dataclasses.is_dataclass(value):
            choice = getattr(type(value), "get_choice_name", None)
            if choice is not None:
                with contextlib.suppress(Exception):
                    lines.append(
                        f"  {key}={choice(type(value))}  (a registered type; `lerobot info` lists them)"
                    )
            lines.append(config_help(type(value), value, key + "."))
            continue
        doc = get_attribute_docstring(cls, f.name)
        text = " ".join((doc.comment_above or doc.comment_inline or doc.docstring_below or "").split())
        shown = "(required)" if value is dataclasses.MISSING else spell(value)
        lines.append(f"  {key}={shown}" + (f"  {text}" if text else ""))
    return "\n".join(line for line in lines if line)


def split_own(cls: type, tokens: list[str], *, command: str, aliases: dict[str, str] | None = None):
    """Take the front door's own keys (the fields of the dataclass ``cls``) out of tokens bound for LeRobot.

    ``lerobot train threads=1 policy=mlp ...``: ``threads`` is the front door's, the rest is lerobot-train's.
    ``aliases`` maps a spelling users write (``rerun.spawn``) to its field (``rerun_spawn``).

    Returns:
        ``(config, rest)``: ``cls`` parsed by :func:`parse_config` from the own tokens, and the other tokens in
        their order.
    """
    import dataclasses

    aliases = aliases or {}
    own_keys = {f.name for f in dataclasses.fields(cls)}
    own, rest = [], []
    for tok in tokens:
        key, eq, value = tok.lstrip("-").partition("=")
        key = aliases.get(key, key)
        if eq and key in own_keys:
            own.append(f"{key}={value}")
        else:
            rest.append(tok)
    return parse_config(cls, own, command=command), rest
