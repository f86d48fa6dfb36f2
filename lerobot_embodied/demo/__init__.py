"""``lerobot demo``: the main job end to end on the embedded default task, as the commands a user would type.

Usage::

    lerobot demo [out=demo_out] [seed=0] [tiny=true] [overwrite=true] [hub_id=demo/fetch_push_rh_diffusion]
                 [demos=10] [rounds=2] [episodes_per_round=15] [steps_per_round=700] [trials=80]
                 [eval_episodes=50] [dagger_eval_episodes=20] [task=FetchPush-v4]

Steps 1-6 each run, as a subprocess, the ``lerobot`` command a user would type (``report.md`` lists them):

1. ``lerobot record-demos``: the scripted expert's FetchPush demonstrations for behaviour cloning (as many episodes
   as DAgger's final aggregate holds, so both arms spend the same number of expert labels);
2. ``lerobot train policy=rh_diffusion``: behaviour cloning, ``(rounds + 1) * steps_per_round`` steps;
3. ``lerobot dagger``: ``demos`` expert demonstrations, then ``rounds`` mixture rounds of ``episodes_per_round``
   episodes labelled by the expert, ``steps_per_round`` warm-started steps each (the same total steps as BC);
4. ``lerobot compare``: the two on the same seeds in a randomized interleaved order, exact McNemar test, Wilson
   intervals and the sequential test (it may stop early);
5. ``lerobot push``: the better one (by the comparison's point estimate; the verdict says whether that is
   significant) to the Hub-style local cache as ``hub_id``;
6. ``lerobot eval policy.path=<hub_id> ... rerun=...``: loaded back by its id in a fresh process, evaluated on seeds
   no other step used (the ``reload`` range of :mod:`lerobot_embodied.seeds`; every step's range is disjoint), and one of its episodes written as a Rerun recording;
7. ``out/report.md`` (and ``out/demo.json``): the commands with their wall times, the DAgger learning curve against
   expert labels (BC at its label budget beside it), the forest plot of the comparison's intervals, and the
   three-line verdict, which also states the floor: how many evaluation seeds start solved (a policy that never
   moves succeeds on exactly those) and how many successes each arm has beyond them.

``tiny=true`` shrinks every setting for a smoke test (about a minute of compute after the imports); explicit options
win over it. Exit status: 0 done, 2 a usage error, 1 a step that failed (its log is in ``out/logs``).
"""

from .config import DEFAULT_TASK, TINY, DemoConfig, parse_demo_args
from .run import run_demo
from .steps import StepFailedError

__all__ = ["DEFAULT_TASK", "TINY", "DemoConfig", "StepFailedError", "parse_demo_args", "run_demo"]
