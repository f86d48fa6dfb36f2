"""A group-sequential A/B test for two Bernoulli arms, with early stopping for efficacy and for futility.

Design (written for this package; the best-known implementation of a related idea, STEP, is under a
non-commercial license and only cited here: Snyder et al., "Is Your Policy Better? Rigorous Sequential
Testing for Robot Policy Comparisons", 2025):

* Episodes come in **pairs** ``(a_i, b_i)``: both arms on the same seed (paired design) or simply the i-th
  episode of each arm (independent arms). Only **discordant** pairs (exactly one arm succeeds) carry
  information about ``p_a - p_b``. Under ``H0: p_a = p_b`` each discordant pair favours A with probability
  exactly 1/2, whatever the common rate and whatever the correlation between the arms, so the walk
  ``S_d = (#A-only) - (#B-only)`` after ``d`` discordant pairs is a simple symmetric random walk under H0.
  No nuisance parameter remains, and all error rates below are computed **exactly** by dynamic programming.
* A look happens at every discordant pair ``d = 1..M`` (fully sequential; information fraction ``t = d/M``).
  Efficacy: stop and reject ``H0`` when ``|S_d| >= c_d``; the boundary ``c_d`` is the smallest integer whose
  cumulative H0 crossing probability stays within the two-sided alpha-spending function ``alpha(t)``
  (Lan & DeMets 1983; O'Brien-Fleming-type by default, Pocock-type on request).
* Futility (non-binding): stop and keep ``H0`` when ``|S_d| <= f_d``; ``f_d`` is the largest band whose
  cumulative probability under the design alternative ``theta1 = P(A wins | discordant)`` stays within the
  beta-spending function ``beta(t)``. The efficacy boundaries are computed ignoring futility, so the Type-I
  error is at most alpha whether or not futility stops are honoured.
* If the trial budget (pairs) runs out after ``d < M`` discordant pairs, a final look at ``d`` spends all the
  remaining alpha. The number of discordant pairs is independent of who wins them under H0, so this keeps the
  exact level.

Data contract: outcomes are 0/1 per episode; a pair is ``(a, b)``; ``theta = P(a=1, b=0) / P(a != b)``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy import stats

from . import _validate

SPENDING_FUNCTIONS: tuple[str, ...] = ("obrien_fleming", "pocock")

#: Decisions of :class:`SequentialTest`.
CONTINUE = "continue"
A_BETTER = "a_better"
B_BETTER = "b_better"
FUTILITY = "futility"
NO_DIFFERENCE = "no_difference"


def spending(t: float | np.ndarray, total: float, kind: str = "obrien_fleming") -> np.ndarray:
    """Cumulative error spent by information fraction ``t`` in [0, 1] (Lan-DeMets spending functions).

    ``obrien_fleming``: ``2 - 2 Phi(z_{1-total/2} / sqrt(t))``; ``pocock``: ``total * ln(1 + (e - 1) t)``.
    Both equal ``total`` at ``t = 1`` and 0 at ``t = 0``.
    """
    if kind not in SPENDING_FUNCTIONS:
        raise ValueError(f"`spending` must be one of {SPENDING_FUNCTIONS}. Got {kind!r}.")
    t = np.clip(np.asarray(t, dtype=float), 0.0, 1.0)
    if kind == "pocock":
        return total * np.log1p((math.e - 1.0) * t)
    z = stats.norm.isf(total / 2.0)
    with np.errstate(divide="ignore"):
        out = 2.0 * stats.norm.sf(z / np.sqrt(t))
    return np.where(t > 0, out, 0.0)


def _step(dist: np.ndarray, theta: float) -> np.ndarray:
    """One discordant pair: ``W`` (A-wins count) goes up with probability ``theta``."""
    out = np.empty(dist.size + 1)
    out[:-1] = (1.0 - theta) * dist
    out[-1] = 0.0
    out[1:] += theta * dist
    return out


def _cum_top(dist: np.ndarray, d: int) -> np.ndarray:
    """``out[j] = P(|S_d| >= d - 2j)`` for ``j = 0..d//2`` (``W = j`` and ``W = d - j`` give ``|S| = d - 2j``)."""
    half = d // 2
    lower = dist[: half + 1].copy()
    upper = dist[d - half :][::-1].copy()  # dist[d - j] for j = 0..half
    if d % 2 == 0:
        upper[half] = 0.0  # the centre W = d/2 is counted once
    return np.cumsum(lower + upper)


def _efficacy_index(dist0: np.ndarray, d: int, budget: float) -> int:
    """Largest j with ``P0(|S_d| >= d - 2j) <= budget`` (so ``c_d = d - 2j``); -1 when none qualifies."""
    cum = _cum_top(dist0, d)
    return int(np.searchsorted(cum, budget + 1e-12, side="right")) - 1


def _reject_region_zero(dist: np.ndarray, d: int, j: int) -> float:
    """Zero the states with ``|S_d| >= d - 2j`` (W <= j or W >= d - j); return the mass removed."""
    if j < 0:
        return 0.0
    lo, hi = dist[: j + 1], dist[d - j :]
    if d - j <= j:  # the two tails overlap: everything
        mass = float(dist.sum())
        dist[:] = 0.0
        return mass
    mass = float(lo.sum() + hi.sum())
    dist[: j + 1] = 0.0
    dist[d - j :] = 0.0
    return mass


@dataclass
class SequentialDesign:
    """Boundaries of the sequential test for at most ``max_discordant`` (M) discordant pairs.

    Build it with :meth:`create` (fixed M; solves ``theta1`` for the requested power unless given) or with
    :func:`~lerobot_embodied_eval.planning.plan_sequential` (fixed effect; solves M).

    Attributes:
        max_discordant: M, the last look.
        alpha: two-sided Type-I error bound.
        power: the target power against ``theta1``.
        theta1: design alternative ``P(A wins | discordant)`` in (1/2, 1) (symmetric: ``1 - theta1`` too).
        spending: alpha/beta spending function name.
        efficacy: (M+1,) int; reject at look d when ``|S_d| >= efficacy[d]`` (``d + 1`` means impossible).
        futility: (M+1,) int; stop for futility at look d when ``|S_d| <= futility[d]`` (-1 means never).
        alpha_spent: (M+1,) cumulative exact H0 rejection probability by look d (efficacy only).
        achieved_power: exact probability of rejecting by M under ``theta1`` (futility honoured).
    """

    max_discordant: int
    alpha: float
    power: float
    theta1: float
    spending: str
    efficacy: np.ndarray
    futility: np.ndarray
    alpha_spent: np.ndarray
    achieved_power: float
    use_futility: bool = True
    _final_cache: dict[int, int] = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def create(
        cls,
        max_discordant: int,
        *,
        alpha: float = 0.05,
        power: float = 0.8,
        theta1: float | None = None,
        spending: str = "obrien_fleming",
        futility: bool = True,
    ) -> SequentialDesign:
        """Boundaries for M looks; with ``theta1=None`` it is solved so the design has ``power`` against it.

        Args:
            max_discordant: M >= 1.
            alpha: two-sided level in (0, 1).
            power: target power in (0, 1); drives the futility boundary through ``beta = 1 - power``.
            theta1: design alternative in (1/2, 1), or None to solve it by bisection.
            spending: ``obrien_fleming`` or ``pocock``.
            futility: False disables futility stops (efficacy-only design).
        """
        m = _validate.count("max_discordant", max_discordant, allow_zero=False)
        alpha = _validate.level(alpha, "alpha")
        power = _validate.level(power, "power")
        if spending not in SPENDING_FUNCTIONS:
            raise ValueError(f"`spending` must be one of {SPENDING_FUNCTIONS}. Got {spending!r}.")
        if theta1 is None:
            lo, hi = 0.5, 1.0 - 1e-9
            if _boundaries(m, alpha, power, hi, spending, futility)[3] < power:
                theta1 = hi  # even a certain winner is not detected with this power at this M
            else:
                for _ in range(32):
                    mid = 0.5 * (lo + hi)
                    if _boundaries(m, alpha, power, mid, spending, futility)[3] >= power:
                        hi = mid
                    else:
                        lo = mid
                theta1 = hi
        theta1 = float(theta1)
        if not (0.5 < theta1 < 1.0):
            raise ValueError(f"`theta1` = P(A wins | discordant) must be in (0.5, 1). Got {theta1!r}.")
        eff, fut, spent, pw = _boundaries(m, alpha, power, theta1, spending, futility)
        return cls(m, alpha, power, theta1, spending, eff, fut, spent, pw, futility)

    def final_bound(self, d: int) -> int:
        """Efficacy boundary for a final look at ``d < M`` forced by the trial budget (spends all alpha)."""
        d = _validate.count("d", d)
        if d >= self.max_discordant:
            return int(self.efficacy[self.max_discordant])
        if d == 0:
            return 1  # |S_0| = 0 never reaches it
        if d not in self._final_cache:
            dist0 = np.ones(1)
            for j in range(1, d):
                dist0 = _step(dist0, 0.5)
                _reject_region_zero(dist0, j, (j - int(self.efficacy[j])) // 2)
            dist0 = _step(dist0, 0.5)
            prior = float(self.alpha_spent[d - 1])
            self._final_cache[d] = d - 2 * _efficacy_index(dist0, d, self.alpha - prior)
        return self._final_cache[d]

    def operating_characteristics(self, theta: float) -> dict[str, float]:
        """Exact behaviour without a pair budget when ``P(A wins | discordant) = theta``.

        Returns:
            ``reject`` (either direction), ``reject_a`` (A declared better), ``futility`` (stopped early or at M
            without rejection) and ``expected_discordant`` (E[d at stop]). Multiply the latter by ``1 / q``
            (q = discordance probability) for expected pairs (Wald's identity).
        """
        theta = _validate.probability(theta, "theta")
        m = self.max_discordant
        dist = np.ones(1)
        rej = rej_a = fut = exp_d = 0.0
        for d in range(1, m + 1):
            dist = _step(dist, theta)
            w = np.arange(d + 1)
            s = 2 * w - d
            hit = np.abs(s) >= self.efficacy[d]
            rej_a += dist[hit & (s > 0)].sum()
            r = dist[hit].sum()
            rej += r
            dist[hit] = 0.0
            stop_f = np.abs(s) <= self.futility[d] if d < m else np.ones(d + 1, dtype=bool)
            f = dist[stop_f].sum()
            fut += f
            dist[stop_f] = 0.0
            exp_d += d * (r + f)
        return {"reject": rej, "reject_a": rej_a, "futility": fut, "expected_discordant": exp_d}

    def to_dict(self) -> dict:
        """JSON form (boundaries as lists)."""
        return {
            "max_discordant": self.max_discordant,
            "alpha": self.alpha,
            "power": self.power,
            "theta1": self.theta1,
            "spending": self.spending,
            "use_futility": self.use_futility,
            "achieved_power": self.achieved_power,
            "exact_type1": float(self.alpha_spent[-1]),
            "efficacy": self.efficacy.tolist(),
            "futility": self.futility.tolist(),
        }


def _boundaries(
    m: int, alpha: float, power: float, theta1: float, kind: str, use_futility: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    beta = 1.0 - power
    a_spend = spending(np.arange(m + 1) / m, alpha, kind)
    b_spend = spending(np.arange(m + 1) / m, beta, kind)
    eff = np.zeros(m + 1, dtype=np.int64)
    fut = np.full(m + 1, -1, dtype=np.int64)
    spent = np.zeros(m + 1)
    eff[0] = 1
    dist0 = np.ones(1)  # H0, efficacy only (non-binding futility)
    dist1 = np.ones(1)  # H1, both boundaries
    spent_a = spent_b = power_acc = 0.0
    for d in range(1, m + 1):
        dist0 = _step(dist0, 0.5)
        dist1 = _step(dist1, theta1)
        jc = _efficacy_index(dist0, d, a_spend[d] - spent_a)
        eff[d] = d - 2 * jc  # jc = -1 gives d + 2 > d: never
        spent_a += _reject_region_zero(dist0, d, jc)
        spent[d] = spent_a
        power_acc += _reject_region_zero(dist1, d, jc)
        if use_futility and d < m:
            # band |S| <= d - 2j is W in [j, d - j]; its H1 mass is total - P1(|S| >= d - 2j + 2)
            cum1 = _cum_top(dist1, d)
            total = cum1[-1]
            band = total - np.concatenate(([0.0], cum1[:-1]))  # band[j] = mass of |S| <= d - 2j
            ok = np.nonzero(band[jc + 1 :] <= b_spend[d] - spent_b + 1e-12)[0]
            if ok.size:
                j = jc + 1 + int(ok[0])
                fut[d] = d - 2 * j
                spent_b += float(dist1[j : d - j + 1].sum())
                dist1[j : d - j + 1] = 0.0
    fut[m] = eff[m] - 1  # the last look: whatever is not rejected stops
    return eff, fut, spent, float(power_acc)


@dataclass
class SequentialTest:
    """The running test: feed it pairs as they finish, stop when :attr:`decision` is not ``continue``.

    Args:
        design: the :class:`SequentialDesign` (boundaries).
        max_pairs: the pair budget (trials per arm), or None for no budget (stops at M discordant pairs).

    Attributes:
        n_pairs, discordant, s: pairs seen, discordant pairs seen, ``#A-only - #B-only``.
        path: one ``(n_pairs, discordant, s)`` per look (for the boundary plot).
        decision: ``continue``, ``a_better``, ``b_better``, ``futility`` or ``no_difference``.
    """

    design: SequentialDesign
    max_pairs: int | None = None
    n_pairs: int = 0
    discordant: int = 0
    s: int = 0
    path: list[tuple[int, int, int]] = field(default_factory=list)
    decision: str = CONTINUE

    def __post_init__(self) -> None:
        if self.max_pairs is not None:
            self.max_pairs = _validate.count("max_pairs", self.max_pairs, allow_zero=False)

    @property
    def stopped(self) -> bool:
        return self.decision != CONTINUE

    def update(self, a: int, b: int) -> str:
        """Add one pair of 0/1 outcomes (A's, B's) and return the decision."""
        if self.stopped:
            raise ValueError(f"The test already stopped with decision {self.decision!r}; start a new one.")
        if a not in (0, 1, True, False) or b not in (0, 1, True, False):
            raise ValueError(f"Pair outcomes must be 0/1. Got a={a!r}, b={b!r}.")
        self.n_pairs += 1
        if a != b:
            self.discordant += 1
            self.s += 1 if a else -1
            d, m = self.discordant, self.design.max_discordant
            self.path.append((self.n_pairs, d, self.s))
            if abs(self.s) >= self.design.efficacy[d]:
                self.decision = A_BETTER if self.s > 0 else B_BETTER
            elif d >= m:
                self.decision = NO_DIFFERENCE
            elif abs(self.s) <= self.design.futility[d]:
                self.decision = FUTILITY
        if not self.stopped and self.max_pairs is not None and self.n_pairs >= self.max_pairs:
            self.finish()
        return self.decision

    def finish(self) -> str:
        """Final look when the pair budget ends early: spend the remaining alpha at the current ``d``."""
        if self.stopped:
            return self.decision
        if self.discordant and abs(self.s) >= self.design.final_bound(self.discordant):
            self.decision = A_BETTER if self.s > 0 else B_BETTER
        else:
            self.decision = NO_DIFFERENCE
        return self.decision

    def to_dict(self) -> dict:
        return {
            "n_pairs": self.n_pairs,
            "discordant": self.discordant,
            "s": self.s,
            "decision": self.decision,
            "path": [list(p) for p in self.path],
        }


@dataclass(frozen=True)
class SimulationResult:
    """Monte-Carlo behaviour of a design: rates over ``n_sims`` trials and the mean pairs used.

    ``reject_se`` is the binomial Monte-Carlo standard error of ``reject``.
    """

    n_sims: int
    reject: float
    reject_a: float
    futility: float
    mean_pairs: float
    max_pairs: int
    reject_se: float

    def to_dict(self) -> dict:
        return asdict(self)


def pair_probabilities(p_a: float, p_b: float, p_discordant: float | None = None) -> tuple[float, float]:
    """``(P(A only), P(B only))`` for marginal rates; independent arms unless ``p_discordant`` is given."""
    p_a = _validate.probability(p_a, "p_a")
    p_b = _validate.probability(p_b, "p_b")
    if p_discordant is None:
        return p_a * (1 - p_b), p_b * (1 - p_a)
    q = _validate.probability(p_discordant, "p_discordant")
    delta = p_a - p_b
    p10, p01 = (q + delta) / 2.0, (q - delta) / 2.0
    both = p_b - p01  # P(1, 1)
    if p01 < -1e-12 or p10 < -1e-12 or both < -1e-12 or 1 - both - q < -1e-12:
        raise ValueError(
            f"`p_discordant`={q} is impossible for p_a={p_a}, p_b={p_b}: it must lie in "
            f"[|p_a - p_b|, min(p_a + p_b, 2 - p_a - p_b)]."
        )
    return max(p10, 0.0), max(p01, 0.0)


def simulate(
    design: SequentialDesign,
    p_a: float,
    p_b: float,
    *,
    max_pairs: int,
    n_sims: int = 10_000,
    p_discordant: float | None = None,
    seed: int | None = None,
    rng: np.random.Generator | None = None,
) -> SimulationResult:
    """Simulate ``n_sims`` sequential trials (vectorised; the same rule as :class:`SequentialTest`).

    Args:
        design: the boundaries.
        p_a, p_b: true success rates.
        max_pairs: pair budget per trial (trials per arm).
        n_sims: number of simulated trials.
        p_discordant: P(a != b) for a paired design; None means independent arms.
        seed, rng: pass one; ``rng`` wins. Nothing touches global RNG state.
    """
    n_sims = _validate.count("n_sims", n_sims, allow_zero=False)
    max_pairs = _validate.count("max_pairs", max_pairs, allow_zero=False)
    rng = rng if rng is not None else np.random.default_rng(seed)
    p10, p01 = pair_probabilities(p_a, p_b, p_discordant)
    m = design.max_discordant
    eff = np.append(design.efficacy, np.iinfo(np.int64).max)  # index M+1.. never looks
    fut = np.append(design.futility, -1)
    rejected = np.zeros(n_sims, dtype=bool)
    rej_a = np.zeros(n_sims, dtype=bool)
    futile = np.zeros(n_sims, dtype=bool)
    pairs = np.zeros(n_sims, dtype=np.int64)
    chunk = max(1, 2_000_000 // max_pairs)
    for start in range(0, n_sims, chunk):
        k = min(chunk, n_sims - start)
        u = rng.random((k, max_pairs))
        win_a = u < p10
        win_b = (u >= p10) & (u < p10 + p01)
        inc = win_a | win_b
        d = np.cumsum(inc, axis=1)
        s = np.cumsum(win_a.astype(np.int64) - win_b, axis=1)
        look = inc & (d <= m)
        dd = np.minimum(d, m + 1)
        e_hit = look & (np.abs(s) >= eff[dd])
        f_hit = look & ~e_hit & ((np.abs(s) <= fut[dd]) | (d == m))
        stop = e_hit | f_hit
        any_stop = stop.any(axis=1)
        first = np.where(any_stop, stop.argmax(axis=1), max_pairs - 1)
        rows = np.arange(k)
        s_at = s[rows, first]
        d_at = d[rows, first]
        e_at = e_hit[rows, first]
        final = ~any_stop
        bounds = np.array([design.final_bound(int(x)) for x in d_at[final]], dtype=np.int64)
        e_final = np.zeros(k, dtype=bool)
        e_final[final] = (d_at[final] > 0) & (np.abs(s_at[final]) >= bounds)
        rj = (any_stop & e_at) | e_final
        sl = slice(start, start + k)
        rejected[sl] = rj
        rej_a[sl] = rj & (s_at > 0)
        futile[sl] = any_stop & ~e_at & (d_at < m)
        pairs[sl] = first + 1
    r = float(rejected.mean())
    return SimulationResult(
        n_sims=n_sims,
        reject=r,
        reject_a=float(rej_a.mean()),
        futility=float(futile.mean()),
        mean_pairs=float(pairs.mean()),
        max_pairs=max_pairs,
        reject_se=math.sqrt(max(r * (1 - r), 1e-12) / n_sims),
    )
