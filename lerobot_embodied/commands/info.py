"""``lerobot info [--all]``: the plugin policy and env types with their distribution and version."""

from __future__ import annotations

from lerobot_embodied.args import CliError


def main(tokens: list[str]) -> int:
    """``lerobot info [--all]``: the plugin policy and env types (``--all``: LeRobot's built-ins too).

    Without ``--all`` the types are read from the plugins' source (:func:`~lerobot_embodied.plugins.declared_types`),
    so nothing of LeRobot's is imported; ``--all`` asks LeRobot's registries after importing everything.
    """
    from lerobot_embodied.plugins import declared_types, registered_types

    if any(t not in ("--all",) for t in tokens):
        raise CliError(f"`lerobot info` takes only --all (built-in types too); got {tokens}.")
    rows = registered_types(include_builtin=True) if "--all" in tokens else declared_types()
    header = ("kind", "type", "distribution", "version")
    table = [header] + [(r.kind, r.name, r.distribution, r.version) for r in rows]
    widths = [max(len(row[i]) for row in table) for i in range(len(header))]
    for row in table:
        print("  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip())
    return 0
