"""Ranking, significance and ties.

The rule (stated in words in every report)
------------------------------------------
Residuals are scaled by the test's own scatter (`target` docstring), so
``chi2 = sum r^2`` is -2 log-likelihood up to a constant.  Every effect
contains the unchanged model as a limit of its parameters (kt, kr -> inf,
mass -> 0, factor -> 1), so the baseline is *nested* in each effect and
the **likelihood-ratio statistic** ``D = chi2_baseline - chi2_fit`` is,
when the effect is absent, distributed as chi-square with ``k`` degrees
of freedom (k = number of fitted parameters; with the null on a bound the
true distribution is a mixture that lies below chi2_k, so the test is
conservative).  An effect is **significant** when ``P(chi2_k > D) <
ALPHA`` (0.01).  A searched location (added-mass over n GRIDs) is a look
at n hypotheses: the p-value is multiplied by n (Bonferroni).

When even the best effect leaves a misfit well above the scatter
(``c = chi2_best / (n - k) > 1``: something else is missing, or the
scatter was optimistic), D is divided by c before the test (the
quasi-likelihood correction of Burnham & Anderson, QAIC): an effect must
explain much more than the noise *and* than the unexplained rest.

Why a likelihood ratio and not AIC/BIC for significance: the scatter is
known and the models are nested, so D has a known null distribution and
gives a p-value with a stated error rate; AIC's fixed penalty of 2 per
parameter would call a noise-level fall significant about 16 % of the
time for one parameter (too lenient for a tool that names a winner), and
BIC's ``ln n`` depends on how many modes happened to be measured.

Adequacy (goodness of fit): a significant fall says the effect is better
than the unchanged model, not that it explains the test.  Each fitted
effect's own ``chi2`` is therefore also tested against the chi-square law
with ``n - k'`` degrees of freedom (k' counts a searched location as a
parameter): the effect is **adequate** when ``P(chi2_{n-k'} > chi2) >=
ALPHA`` and no parameter ended on the far side of its search range (a bound
that is not the unchanged model's limit: the fit wanted to go further than
the effect allows).  ``significant`` (the JSON key) is the conjunction:
better than the baseline *and* adequate.  An effect that is better but not
adequate is reported as "better than nothing, but does not explain the
test" (``verdict``).  No division by c here: c is itself the misfit being
judged.

Ranking and ties: the effects are not nested in one another, so they are
ordered by ``AIC = chi2 / c + 2 k'`` (k' counts a searched location as a
parameter), the error left after the fit penalised by what was fitted.
Two effects whose AIC differ by less than `TIE_AIC` (2, Burnham &
Anderson's "no real preference") are reported as indistinguishable by
these data (e.g. density vs modulus from frequencies: only E/rho counts).
"""
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.stats import chi2 as chi2_dist

ALPHA = 0.01
TIE_AIC = 2.0

EXPLAINS = "explains the test"
BETTER_ONLY = "better than nothing, but does not explain the test"
NOT_SIGNIFICANT = "not significant"


@dataclass
class Ranked:
    """One ranked effect (the JSON entry plus what made it)."""

    rank: int
    effect: object
    values: dict
    location: object
    location_json: dict
    chi2: float
    error: float
    explained: float
    k: int
    n_locations: int
    delta_chi2: float = 0.0
    p_value: float = 1.0
    significant: bool = False
    aic: float = math.inf
    ties: list = field(default_factory=list)
    at_bound: tuple = ()
    paired_f: np.ndarray = None
    why: str = ""
    better: bool = False        # the likelihood-ratio verdict alone
    adequate: bool = False      # chi2 consistent with the test's scatter, no far bound
    dof: int = 0                # n - k' of the goodness-of-fit test
    fit_p: float = 0.0          # P(chi2_dof > chi2)
    far_bound: tuple = ()       # parameters on the far (not the unchanged model's) bound
    bounds: tuple = None        # (lower, upper) dicts of the fit

    @property
    def verdict(self):
        if self.better and self.adequate:
            return EXPLAINS
        if self.better:
            return BETTER_ONLY
        return NOT_SIGNIFICANT

    @property
    def name(self):
        return self.effect.name


def overdispersion(chi2_best, n, k):
    """c = max(1, chi2_best / (n - k))."""
    return max(1.0, float(chi2_best) / max(1, n - k))


def judge(entries, chi2_baseline, n_residual, alpha=ALPHA):
    """Fill significance, AIC, ties and ranks of ``entries`` (list of `Ranked`); sorted copy back."""
    ok = [e for e in entries if np.isfinite(e.chi2)]
    if not ok:
        return entries, 1.0
    best = min(ok, key=lambda e: e.chi2)
    c = overdispersion(best.chi2, n_residual, best.k)
    for e in entries:
        if not np.isfinite(e.chi2):
            e.delta_chi2, e.p_value, e.significant, e.aic = 0.0, 1.0, False, math.inf
            continue
        e.delta_chi2 = max(0.0, (chi2_baseline - e.chi2) / c)
        p = float(chi2_dist.sf(e.delta_chi2, e.k))
        e.p_value = min(1.0, p * max(1, e.n_locations))
        e.better = e.p_value < alpha
        k_eff = e.k + (1 if e.n_locations > 1 else 0)
        e.dof = max(1, n_residual - k_eff)
        e.fit_p = float(chi2_dist.sf(e.chi2, e.dof))
        e.far_bound = far_bounds(e.effect, e.values, e.at_bound, e.bounds)
        e.adequate = e.fit_p >= alpha and not e.far_bound
        e.significant = e.better and e.adequate
        e.aic = e.chi2 / c + 2.0 * k_eff
    entries = sorted(entries, key=lambda e: (e.aic, e.chi2))
    for r, e in enumerate(entries, 1):
        e.rank = r
    for e in entries:
        e.ties = [o.name for o in entries if o is not e and np.isfinite(o.aic)
                  and abs(o.aic - e.aic) < TIE_AIC]
    return entries, c


def far_bounds(effect, values, at_bound, bounds=None):
    """Names in ``at_bound`` whose value sits on a bound that is neither the unchanged
    model's limit (the null) nor a physical end (``limit``: kr -> 0, a pinned
    support): the search range, not the data, stopped the fit there.
    ``bounds``: (lower, upper) dicts for this subject (default: the parameters')."""
    lower, upper = bounds if bounds is not None else (
        {p.name: p.lower for p in effect.parameters}, {p.name: p.upper for p in effect.parameters})
    out = []
    for p in effect.parameters:
        if p.name not in at_bound:
            continue
        v, lo, hi = values[p.name], lower[p.name], upper[p.name]
        u, ulo, uhi = (p.to_search(max(x, 1e-300)) if p.log else x for x in (v, lo, hi))
        at_upper = abs(u - uhi) < abs(u - ulo)
        null_side = p.null >= hi if at_upper else p.null <= lo
        limit_side = p.limit >= hi if at_upper else p.limit <= lo     # False for nan
        if not (null_side or limit_side):
            out.append(p.name)
    return tuple(out)


def critical(k, n_locations=1, alpha=ALPHA):
    """The D above which an effect with k parameters (and n searched locations) is significant."""
    return float(chi2_dist.isf(alpha / max(1, n_locations), k))
