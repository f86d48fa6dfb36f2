"""lerobot_policy_tok_vla: the tokenized VLA policy (`--policy.type=tok_vla`) and its action tokenizers.

The action tokenizers (``lerobot_policy_tok_vla.tokenizers``) are a library of their own and must stay light
(numpy only for the binning kinds), so this package imports LeRobot only when LeRobot is already loaded:

* inside any LeRobot script (``lerobot-train``, ``lerobot-eval``, ...) plugin discovery imports this package after
  LeRobot, so the ``tok_vla`` config type is registered right away (LeRobot's factory then imports
  ``modeling_tok_vla`` lazily);
* otherwise ``TokVLAConfig`` / ``make_tok_vla_pre_post_processors`` are imported (and the type registered) on
  first attribute access, e.g. ``from lerobot_policy_tok_vla import TokVLAConfig``.
"""

import importlib
import sys
from typing import Any

__version__ = "0.1.0"

_LAZY = {
    "TokVLAConfig": "configuration_tok_vla",
    "make_tok_vla_pre_post_processors": "processor_tok_vla",
}


def register() -> None:
    """Register the ``tok_vla`` policy type with LeRobot (imports the config and processor modules)."""
    for module in set(_LAZY.values()):
        importlib.import_module(f"{__name__}.{module}")


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


if "lerobot" in sys.modules:  # plugin discovery or a LeRobot user: register the policy type now
    register()

__all__ = ["TokVLAConfig", "make_tok_vla_pre_post_processors", "register"]
