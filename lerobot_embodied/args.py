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
