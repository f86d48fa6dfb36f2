"""lerobot_policy_tok_vla: action tokenizers (``lerobot_policy_tok_vla.tokenizers``) for tokenized VLA policies.

LeRobot's plugin discovery imports this package in every ``lerobot-train`` run, so it imports nothing heavy: the
tokenizers live in the ``tokenizers`` subpackage and are imported on use. The tok_vla policy type is not registered
yet.
"""

__version__ = "0.1.0"
