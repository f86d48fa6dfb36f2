"""Honest statistics for robot policy evaluation (numpy + scipy only; importing this pulls in no torch/lerobot).

Public API (data contracts in each docstring):

* intervals: :func:`proportion_ci` (wilson, wilson_cc, clopper_pearson, jeffreys, agresti_coull, wald)
* two arms: :func:`newcombe_difference`, :func:`z_test`, :func:`fisher_test`, :func:`barnard_test`,
  :func:`boschloo_test`, :class:`PairedCounts`, :func:`mcnemar_exact`, :func:`paired_difference_ci`,
  :func:`compare_independent`, :func:`compare_paired`
* planning: :func:`n_per_arm_independent`, :func:`n_pairs_paired`, :func:`minimal_detectable_difference`,
  :func:`plan_sequential`, :func:`plot_sample_size`
* sequential: :class:`SequentialDesign`, :class:`SequentialTest`, :func:`simulate`
* many comparisons: :func:`holm`, :func:`benjamini_hochberg`
* continuous metrics: :func:`stratified_bootstrap_ci`
* replicates (training seeds) and equivalence: :func:`t_interval`, :func:`paired_t`, :func:`hierarchical_bootstrap`,
  :func:`tost_t`, :func:`tost_paired_counts`

The ``lerobot stats ...`` commands live in :mod:`lerobot_embodied_eval.cli`; ``lerobot compare`` (which needs
lerobot and torch) in the front door, :mod:`lerobot_embodied.compare`.
"""

from .bootstrap import BootstrapInterval, stratified_bootstrap_ci
from .intervals import METHODS, Interval, UnreliableIntervalWarning, proportion_ci
from .multiple import benjamini_hochberg, holm
from .planning import (
    SequentialPlan,
    minimal_detectable_difference,
    n_pairs_paired,
    n_per_arm_independent,
    plan_sequential,
    plot_sample_size,
    power_independent,
)
from .replicates import (
    Equivalence,
    SeedInterval,
    hierarchical_bootstrap,
    paired_t,
    t_interval,
    tost_paired_counts,
    tost_t,
)
from .sequential import SequentialDesign, SequentialTest, SimulationResult, simulate
from .two_arm import (
    Comparison,
    DifferenceInterval,
    PairedCounts,
    TestResult,
    barnard_test,
    boschloo_test,
    compare_independent,
    compare_paired,
    fisher_test,
    mcnemar_exact,
    newcombe_difference,
    paired_difference_ci,
    z_test,
)

__all__ = [
    "METHODS",
    "BootstrapInterval",
    "Comparison",
    "DifferenceInterval",
    "Equivalence",
    "Interval",
    "PairedCounts",
    "SeedInterval",
    "SequentialDesign",
    "SequentialPlan",
    "SequentialTest",
    "SimulationResult",
    "TestResult",
    "UnreliableIntervalWarning",
    "barnard_test",
    "benjamini_hochberg",
    "boschloo_test",
    "compare_independent",
    "compare_paired",
    "fisher_test",
    "hierarchical_bootstrap",
    "holm",
    "mcnemar_exact",
    "minimal_detectable_difference",
    "n_pairs_paired",
    "n_per_arm_independent",
    "newcombe_difference",
    "paired_difference_ci",
    "paired_t",
    "plan_sequential",
    "plot_sample_size",
    "power_independent",
    "proportion_ci",
    "simulate",
    "stratified_bootstrap_ci",
    "t_interval",
    "tost_paired_counts",
    "tost_t",
    "z_test",
]
