"""One module per ``lerobot`` subcommand, as LeRobot has ``scripts/lerobot_<cmd>.py``; :mod:`lerobot_embodied.cli`
dispatches to their ``main(tokens) -> exit status``.

| command | module | library it drives |
|---|---|---|
| ``train`` | :mod:`.train` | :mod:`lerobot_embodied.training` (LeRobot's loop, the in-memory data path) |
| ``eval`` | :mod:`.eval` | lerobot-eval, :mod:`lerobot_embodied.rollouts` (``backend=``), :mod:`lerobot_embodied.floors` |
| ``record-demos`` | :mod:`.record_demos` | :mod:`lerobot_embodied.record` |
| ``compare`` | :mod:`.compare` | :mod:`lerobot_embodied.compare` |
| ``dagger`` | :mod:`.dagger` | :mod:`lerobot_embodied.dagger` |
| ``push``, ``pull``, ``hub`` | :mod:`.hub` | :mod:`lerobot_embodied.hub` |
| ``view`` | :mod:`.view` | :mod:`lerobot_embodied.viz` |
| ``tokenizer`` | :mod:`.tokenizer` | ``lerobot_policy_tok_vla.tokenizers`` |
| ``experiment`` | :mod:`.experiment` | :mod:`lerobot_embodied.experiments` |
| ``demo`` | :mod:`.demo` | :mod:`lerobot_embodied.demo` |
| ``info`` | :mod:`.info` | :mod:`lerobot_embodied.plugins` |

``lerobot stats`` is the statistics package's own command line (``lerobot_embodied_eval.cli``).
"""
