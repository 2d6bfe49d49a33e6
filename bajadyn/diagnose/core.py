"""The diagnosis: fit every candidate effect, rank, judge, explain.

Contract
--------
``diagnose_modal(source, target, effects=None, executor=None)`` returns a
`Diagnosis`.  ``source`` is a deck path (sent to the workers, which read
and cache it) or a `Model`; ``target`` a `ModalTarget`; ``effects`` a list
of `Effect` (default: every structural effect that applies).  Steps:

1. the baseline: the unchanged model's modes, pairing, residual, error;
2. for global effects, one fit task per starting point (the effect's
   start and its ``extra_starts``); for ``added-mass``, the fixed-shape
   screen over every free GRID (`fit.screen_added_mass`), fits at the
   `N_CANDIDATES` best positions spread `SPACING` apart (and the mirror
   images of the `N_MIRRORED` best on a near-symmetric frame), then a second
   round at the neighbours within `SPACING` (the `N_NEIGHBOURS` best-screened
   and the `N_NEIGHBOURS` nearest) of the best position of each of the
   `N_EXACT` best regions (positions `SPACING` apart) -- all on the
   reanalysis (`fit` docstring);
3. exact solutions: the best start of each effect and, for a located
   effect, the best position of each of the `N_EXACT` best regions are
   polished with exact solves (`fit.polish`).  Regions, not the best
   positions overall: the mirror image of a position on a near-symmetric
   frame fits about as well on the reanalysis, and two neighbours on one
   side would leave the other side unpolished (session 11: a bracket at
   GRID 1305 was reported at its mirror GRID 1405, chi2 4.8, where 1305
   itself gives 1.75);
4. per effect the best exact fit; `rank.judge` for significance (better
   than the baseline and adequate), order, ties;
5. a sentence per effect saying what the fit changed and why it is (not)
   significant.

Progress: a tqdm bar on stderr over the tasks when stderr is a terminal.
"""
import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from .effects.added_mass import AddedMass
from .evaluate import evaluate_modes, n_model_modes, solve
from .executors import SerialExecutor
from .fit import (FitTask, load_subject, mirror_images, pick_candidates, run_fit_task,
                  screen_added_mass)
from .rank import ALPHA, Ranked, critical, judge

log = logging.getLogger(__name__)

N_CANDIDATES = 12
N_MIRRORED = N_CANDIDATES
N_NEIGHBOURS = 6
N_EXACT = 2
SPACING = 0.25  # m


@dataclass
class Diagnosis:
    """What `diagnose_modal` found.

    test, model: names for the report; baseline_error, baseline_chi2;
    n_residual; c: the overdispersion factor used; entries: ranked list of
    `Ranked`; baseline_f (n_test,) paired baseline model frequencies;
    target: the `ModalTarget`; n_evaluations: model solves; seconds: wall time.
    """

    test: str
    model: str
    baseline_error: float
    baseline_chi2: float
    n_residual: int
    c: float
    entries: list
    baseline_f: np.ndarray
    target: object
    n_evaluations: int = 0
    seconds: float = 0.0
    notes: list = field(default_factory=list)
    n_reanalyses: int = 0
    ritz_gap: float = float("nan")
    timings: dict = field(default_factory=dict)   # stage -> wall seconds

    @property
    def significant(self):
        return [e for e in self.entries if e.significant]

    @property
    def winner(self):
        """The best-ranked significant (better than the baseline and adequate) effect, else None."""
        return next((e for e in self.entries if e.significant), None)

    def to_json(self):
        """The JSON object of docs/diagnose.md."""
        out = {"test": self.test, "model": self.model, "baseline": {"error": self.baseline_error},
               "effects": []}
        for e in self.entries:
            item = {"rank": e.rank, "name": e.name,
                    "parameters": {k: _num(v) for k, v in e.values.items()},
                    "location": e.location_json, "error": _num(e.error),
                    "explained": _num(e.explained), "significant": bool(e.significant),
                    "why": e.why}
            item["verdict"] = e.verdict
            item["adequate"] = bool(e.adequate)
            item["better_than_baseline"] = bool(e.better)
            item["goodness_of_fit"] = {"chi2": _num(e.chi2), "dof": int(e.dof),
                                       "p": _num(e.fit_p), "at_bound": list(e.at_bound),
                                       "far_bound": list(e.far_bound)}
            if e.ties:
                item["indistinguishable_from"] = list(e.ties)
            out["effects"].append(item)
        return out


def _num(x):
    x = float(x)
    return x if math.isfinite(x) else None


def _tasks_for(effect, subject, source, target, baseline, result):
    """(tasks, n_locations, screen info) of one effect's first round."""
    n_modes = n_model_modes(target)
    if effect.locations(subject) is None:
        starts = [effect.start_values(subject)] + list(effect.extra_starts(subject))
        return [FitTask(source, effect, target, s, None, n_modes, label=f"start {i}")
                for i, s in enumerate(starts)], 1, None
    grids = effect.locations(subject)
    if isinstance(effect, AddedMass):
        upper = effect.bounds(subject)[1]["mass"]
        score, mass = screen_added_mass(subject.model, result, baseline, target, grids, upper)
        picks = pick_candidates(subject.model, grids, score, N_CANDIDATES, SPACING)
        # the mirror images of the best few: the screen's shapes rank a position and
        # its image apart, frequencies hardly do (`fit.mirror_images`)
        picks = picks + mirror_images(subject.model, grids, picks, N_MIRRORED)
        tasks = [FitTask(source, effect, target, {"mass": max(float(mass[i]), 0.02 * upper)},
                         int(grids[i]), n_modes, label="screen") for i in picks]
        return tasks, len(grids), (np.asarray(grids), score, mass)
    # a user effect with locations: one fit per location (can be many)
    start = effect.start_values(subject)
    return [FitTask(source, effect, target, start, loc, n_modes) for loc in grids], len(grids), None


class _Progress:
    """A tqdm bar on stderr over the fit tasks (only when stderr is a terminal)."""

    def __init__(self, enabled=None):
        import sys
        self.bar = None
        if enabled is None:
            enabled = sys.stderr.isatty()
        if enabled:
            try:
                from tqdm import tqdm
                self.bar = tqdm(total=0, desc="diagnose", unit="fit", file=sys.stderr,
                                leave=False, dynamic_ncols=True)
            except ImportError:
                self.bar = None

    def add(self, n, stage):
        if self.bar is not None:
            self.bar.total += n
            self.bar.set_postfix_str(stage)
            self.bar.refresh()

    def gather(self, futures):
        """Results in submission order, ticking as each finishes."""
        import concurrent.futures as cf
        if self.bar is not None:
            for _ in cf.as_completed(futures):
                self.bar.update(1)
        return [f.result() for f in futures]

    def close(self):
        if self.bar is not None:
            self.bar.close()


def _region_leads(model, outcomes, n):
    """The best-chi2 outcome of each of the ``n`` best regions: `fit.pick_candidates`
    on the outcomes' GRIDs (finite chi2 only, locations `SPACING` apart)."""
    outs = [o for o in outcomes if o.location is not None]
    if not outs:
        return []
    picks = pick_candidates(model, [int(o.location) for o in outs],
                            np.array([o.chi2 for o in outs], float), n, SPACING)
    return [outs[i] for i in picks]


def _run(executor, tasks, progress, stage):
    progress.add(len(tasks), stage)
    return progress.gather([executor.submit(run_fit_task, t) for t in tasks])


def diagnose_modal(source, target, effects=None, executor=None, alpha=ALPHA, progress=None):
    """Fit, rank and judge the effects (module docstring).  ``progress``: show a
    bar on stderr (default: when stderr is a terminal)."""
    from .executors import single_threaded
    bar = _Progress(progress)
    try:
        with single_threaded():
            return _diagnose_modal(source, target, effects, executor, alpha, bar)
    finally:
        bar.close()


def _diagnose_modal(source, target, effects, executor, alpha, progress):
    t_start = time.perf_counter()
    from .registry import select_effects
    subject = load_subject(source)
    model = subject.model
    if effects is None:
        effects = select_effects(None, "impact")
    notes = []
    effects = [e for e in effects if (e.applies_to(subject) or notes.append(
        f"{e.name}: does not apply to this model") and False)]
    timings = {}
    clock = [time.perf_counter()]

    def lap(stage):
        now = time.perf_counter()
        timings[stage] = timings.get(stage, 0.0) + now - clock[0]
        clock[0] = now

    lap("load deck")
    result = solve(model, target)
    baseline = evaluate_modes(model, result, target)
    lap("baseline solve")
    executor = executor or SerialExecutor()
    tasks, n_loc, screens = [], {}, {}
    for effect in effects:
        t, n_loc[effect.name], screens[effect.name] = _tasks_for(
            effect, subject, source, target, baseline, result)
        tasks += t
    lap("added-mass screen")
    outcomes = {e.name: [] for e in effects}
    for o in _run(executor, tasks, progress, "reanalysis fits"):
        outcomes[o.effect].append(o)
    lap("reanalysis fits (incl. bases)")
    # second round of the located search: neighbours of the best position
    tasks = []
    for effect in effects:
        scr = screens.get(effect.name)
        if scr is None or not outcomes[effect.name]:
            continue
        grids, score, mass = scr
        done = {o.location for o in outcomes[effect.name]}
        xyz = model.node_xyz[model.node_index(grids)]
        upper = effect.bounds(subject)[1]["mass"]
        for lead in _region_leads(model, outcomes[effect.name], N_EXACT):
            here = model.node_xyz[model.node_index(int(lead.location))]
            dist = np.linalg.norm(xyz - here, axis=1)
            near = np.nonzero(dist < SPACING)[0]
            # the best-screened and the nearest: the screen can rank a whole side low
            by_score = [i for i in near[np.argsort(score[near])] if int(grids[i]) not in done]
            by_dist = [i for i in near[np.argsort(dist[near])] if int(grids[i]) not in done]
            near = list(dict.fromkeys(by_score[:N_NEIGHBOURS] + by_dist[:N_NEIGHBOURS]))
            done.update(int(grids[i]) for i in near)
            tasks += [FitTask(source, effect, target,
                              {"mass": max(float(lead.values["mass"]), 0.02 * upper)},
                              int(grids[i]), n_model_modes(target), label="neighbour")
                      for i in near]
    for o in _run(executor, tasks, progress, "neighbours"):
        outcomes[o.effect].append(o)
    lap("reanalysis fits (incl. bases)")
    # exact solutions: the best start of each effect, the best N_EXACT locations
    tasks = []
    by_name = {e.name: e for e in effects}
    for name, outs in outcomes.items():
        fine = sorted((o for o in outs if o.ok and not o.exact), key=lambda o: o.chi2)
        if screens.get(name) is not None:      # GRID locations (added-mass): per region
            keep = _region_leads(model, fine, N_EXACT)
        else:                                   # any other location: the best distinct ones
            keep, seen = [], set()
            for o in fine:
                if o.location not in seen:
                    seen.add(o.location)
                    keep.append(o)
            keep = keep[:N_EXACT if n_loc[name] > 1 else 1]
        tasks += [FitTask(source, by_name[name], target, o.values, o.location,
                          n_model_modes(target), label=o.label, stage="exact") for o in keep]
    approximate = {name: [o for o in outs if not o.exact] for name, outs in outcomes.items()}
    for name in outcomes:
        outcomes[name] = [o for o in outcomes[name] if o.exact]
    for o in _run(executor, tasks, progress, "exact solutions"):
        outcomes[o.effect].append(o)
    lap("exact solutions and polish")
    for name, outs in outcomes.items():
        for o in outs:
            log.info("%s %s %s: chi2 %.4g after %d solves, %d reanalyses (gap %.2g)", name,
                     o.location, o.label, o.chi2, o.nfev, o.n_ritz, o.ritz_gap)
    gaps = [o.ritz_gap for outs in outcomes.values() for o in outs if np.isfinite(o.ritz_gap)]
    n_eval = 1 + sum(o.nfev for outs in outcomes.values() for o in outs) + \
        sum(o.nfev for outs in approximate.values() for o in outs)
    n_ritz = sum(o.n_ritz for outs in list(outcomes.values()) + list(approximate.values())
                 for o in outs)
    entries = []
    for effect in effects:
        outs = [o for o in outcomes[effect.name] if o.ok]
        if not outs:
            msg = "; ".join(o.message for o in outcomes[effect.name] + approximate[effect.name]
                            if o.message)[:300]
            notes.append(f"{effect.name}: every fit failed ({msg})")
            continue
        best = min(outs, key=lambda o: o.chi2)
        entries.append(Ranked(
            rank=0, effect=effect, values=best.values, location=best.location,
            location_json=effect.location_json(subject, best.location),
            chi2=best.chi2, error=best.error,
            explained=1.0 - best.error / baseline.error if baseline.error > 0 else 0.0,
            k=len(effect.parameters), n_locations=n_loc[effect.name], at_bound=best.at_bound,
            paired_f=best.paired_f, bounds=effect.bounds(subject)))
        if effect.locations(subject) is not None:
            # exact chi2 where solved, the reanalysis' elsewhere (same location counted once)
            pool = {o.location: o for o in approximate[effect.name]}
            pool.update({o.location: o for o in outs})
            alts = sorted(pool.values(), key=lambda o: o.chi2)
            entries[-1].alternatives = [(o.location, o.chi2, o.values) for o in alts[:4]]
    entries, c = judge(entries, baseline.chi2, target.n_residual, alpha)
    for e in entries:
        e.why = explain(e, baseline, target, c, alpha, model, entries[0])
    return Diagnosis(test=target.name, model=str(getattr(model, "path", "") or ""),
                     baseline_error=float(baseline.error), baseline_chi2=float(baseline.chi2),
                     n_residual=target.n_residual, c=c, entries=entries,
                     baseline_f=baseline.paired_f, target=target, n_evaluations=n_eval,
                     seconds=time.perf_counter() - t_start, notes=notes, n_reanalyses=n_ritz,
                     ritz_gap=max(gaps) if gaps else float("nan"), timings=timings)


def _mode_list(idx):
    """'1-3, 5' from 0-based indices."""
    nums = sorted(int(i) + 1 for i in idx)
    out, run = [], []
    for n in nums:
        if run and n == run[-1] + 1:
            run.append(n)
        else:
            if run:
                out.append(run)
            run = [n]
    if run:
        out.append(run)
    return ", ".join(f"{r[0]}-{r[-1]}" if len(r) > 1 else f"{r[0]}" for r in out)


def _pattern(entry, baseline):
    """What the fitted effect did to the paired modes, in words."""
    f0, f1 = baseline.paired_f, entry.paired_f
    if f1 is None:
        return "changes no paired mode"
    both = np.isfinite(f0) & np.isfinite(f1)
    if not np.any(both):
        return "changes no paired mode"
    change = np.full(len(f0), np.nan)
    change[both] = 100.0 * (f1[both] - f0[both]) / f0[both]
    mag = np.abs(change)
    big = both & (mag >= 0.5 * np.nanmax(mag))
    small = both & ~big
    verb = "lowers" if np.nanmean(change[big]) < 0 else "raises"
    if np.nanmax(mag) < 0.05:
        return "hardly moves any mode (< 0.05 %)"
    lo, hi = np.nanmin(mag[big]), np.nanmax(mag[big])
    text = f"{verb} mode{'s' if big.sum() > 1 else ''} {_mode_list(np.nonzero(big)[0])} " \
           f"{lo:.3g}-{hi:.3g} %" if big.sum() > 1 else \
           f"{verb} mode {_mode_list(np.nonzero(big)[0])} {hi:.3g} %"
    if small.any():
        text += f", the other {int(small.sum())} paired modes {np.nanmax(mag[small]):.2g} % or less"
    if big.sum() >= max(2, 0.8 * both.sum()) and hi <= 1.25 * lo:
        text += ": a uniform shift, the pattern of a stiffness-to-mass ratio"
    return text


def explain(entry, baseline, target, c, alpha, model, first=None):
    """The ``why`` sentence of one effect."""
    eff = entry.effect
    parts = [f"{_pattern(entry, baseline)} -- {eff.summary}" if eff.summary else _pattern(entry, baseline)]
    crit = critical(entry.k, entry.n_locations, alpha) * c
    look = f", Bonferroni over {entry.n_locations} searched locations" if entry.n_locations > 1 else ""
    scale = f", misfit scale c = {c:.3g}" if c > 1.0 else ""
    verdict = "better than the unchanged model" if entry.better else "not significant"
    parts.append(
        f"chi2 against the test's scatter falls {baseline.chi2:.4g} -> {entry.chi2:.4g} "
        f"(n = {target.n_residual} residuals); likelihood ratio D = {entry.delta_chi2:.3g} with "
        f"k = {entry.k} parameter{'s' if entry.k > 1 else ''}{look}{scale}: p = {entry.p_value:.2g}, "
        f"{verdict} at alpha = {alpha:g} (needs a fall of {crit:.3g})")
    if entry.at_bound:
        parts.append(f"ended on its bound in {', '.join(entry.at_bound)}"
                     + (" (the search range may be too narrow)" if entry.far_bound else
                        " (the unchanged model's side)"))
    fit = (f"goodness of fit: chi2 = {entry.chi2:.4g} over {entry.dof} degrees of freedom, "
           f"P(chi2 > that) = {entry.fit_p:.2g}")
    if entry.better and not entry.adequate:
        why_not = []
        if entry.fit_p < alpha:
            why_not.append(f"the misfit left is far above the test's scatter ({fit})")
        if entry.far_bound:
            why_not.append(f"{', '.join(entry.far_bound)} stopped at the end of its range")
        parts.append("better than nothing, but does not explain the test: " + "; ".join(why_not))
    else:
        parts.append(fit + (": adequate" if entry.adequate else ""))
    if entry.rank > 1 and first is not None and np.isfinite(entry.aic):
        gap = entry.aic - first.aic
        if gap >= 2.0:
            parts.append(f"AIC {gap:.3g} above rank 1"
                         + (": essentially no support beside it" if gap > 10 else ": less support"))
    if entry.ties:
        parts.append(f"indistinguishable from {', '.join(entry.ties)} with these data "
                     f"(AIC within 2)")
    alts = getattr(entry, "alternatives", None)
    if alts and len(alts) > 1 and entry.significant:
        close = [a for a in alts[1:] if a[1] - alts[0][1] < 2.0 * max(c, 1.0)]
        if close:
            parts.append("about as good at GRID " + ", ".join(str(a[0]) for a in close))
    return "; ".join(parts)
