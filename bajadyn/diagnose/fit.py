"""Fitting one effect: bounded least squares on the residual vector.

Contract
--------
`FitTask` is one unit of work for an executor: a model source (a deck
path, which workers read once and cache, or a `Model`), an `Effect`, the
`ModalTarget`, a start and (for located effects) a location.
`run_fit_task(task)` -- a module-level function, so it pickles -- fits the
effect's parameters with ``scipy.optimize.least_squares`` (method
``trf``, bounds in the search coordinates: log10 for log parameters,
finite-difference Jacobian with a relative step of 1e-3) and returns a
`FitOutcome`.  Modes are re-paired at every evaluation.  Two stages:

* ``stage="ritz"``: the fit runs on the Rayleigh-Ritz reanalysis of the
  effect (`reanalysis.RitzBasis`, built once per worker process and cached:
  baseline modes, family, basis), from the start and from the best point of
  a scan of the search box (`_scan`); an effect that is not linear in its
  parameters is fitted with exact solves instead (`evaluate.evaluate`);
* ``stage="exact"``: `polish` -- the exact solution at a start (a
  reanalysis optimum), Gauss-Newton steps with the reanalysis Jacobian and
  exact residuals, or a short exact refit when the two disagree.  What is
  reported comes from this stage.

`screen_added_mass` is the cheap first stage of the location search: for
every candidate GRID and a ladder of masses it predicts the frequencies
of the baseline modes with the mode shapes held fixed (Rayleigh quotient
``f(m) = f0 / sqrt(1 + m sum_t phi(g, t)^2)`` for unit-modal-mass shapes,
the mode-shape sensitivity of the frequency to a point mass), scores the
frequency residuals, and keeps the best GRIDs, spread over the frame
(`pick_candidates`).  Only those get fits.
"""
import logging
import os
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from .effects.base import Subject
from .evaluate import basis_vectors, evaluate, evaluate_vectors, n_model_modes

log = logging.getLogger(__name__)

MAX_NFEV = 40
MAX_NFEV_RITZ = 80      # reanalysis evaluations are ~100x cheaper than solves
MAX_NFEV_REFIT = 12
N_POLISH = 2
RITZ_GAP_REFIT = 2e-3   # reanalysis vs exact paired frequency: above this, refit exactly
#: fit on the reanalysis, then polish exactly (False: every evaluation an exact solve, the
#: reference the fast path is tested against in tests/test_diagnose_speed.py)
REANALYSIS = True
DIFF_STEP = 1e-3

_cache = {}


def _source_key(source):
    if not isinstance(source, (str, os.PathLike)):
        return ("model", id(source))
    path = os.fspath(source)
    st = os.stat(path)
    return (os.path.abspath(path), st.st_mtime_ns, st.st_size)


def load_subject(source):
    """A `Subject` for a deck path (cached per process) or a `Model`."""
    if not isinstance(source, (str, os.PathLike)):
        return Subject(model=source)
    from ..model import build_model
    key = _source_key(source)
    subject = _cache.get(key)
    if subject is None:
        _cache.clear()
        _ritz_cache.clear()
        subject = _cache[key] = Subject(model=build_model(os.fspath(source)))
    return subject


_ritz_cache = {}


def n_basis_modes(n_modes):
    """Baseline modes in the reanalysis basis for fits that need ``n_modes``."""
    return int(n_modes + min(60, max(12, n_modes)))


def baseline_basis(source, subject, n_basis):
    """Exact baseline modes for the reanalysis, cached per process and model."""
    key = ("baseline", _source_key(source), n_basis)
    if key not in _ritz_cache:
        from .reanalysis import baseline_modes_global
        _ritz_cache[key] = baseline_modes_global(subject.model, n_basis)
    return _ritz_cache[key]


def _target_key(target):
    """What a basis depends on in the target: the sensor and excitation components."""
    return tuple(np.ascontiguousarray(a).tobytes() for a in (
        target.comp_grid, target.comp_dir, target.comp_rot, target.exc_grid, target.exc_dir,
        target.exc_rot))


def ritz_basis(task, subject):
    """The `RitzBasis` of a task's effect (and location), or None (cached per process)."""
    from .reanalysis import RitzBasis, family_of
    if not REANALYSIS:
        return None
    n_modes = task.n_modes or n_model_modes(task.target)
    n_b = n_basis_modes(n_modes)
    key = ("ritz", _source_key(task.source), task.effect.name, task.location, n_b,
           _target_key(task.target))
    if key in _ritz_cache:
        return _ritz_cache[key]
    lam, phi, red, lu = baseline_basis(task.source, subject, n_b)
    try:
        fam = family_of(task.effect, subject, task.location, baseline=red)
        basis = None
        if fam is not None:
            same = len(fam.dof) == len(red.dof) and np.array_equal(fam.dof, red.dof)
            basis = RitzBasis(fam, subject.model, phi, task.target, factor=lu if same else None)
    except Exception as exc:  # noqa: BLE001 - no reanalysis: exact solves
        log.info("%s: reanalysis unavailable (%s)", task.effect.name, exc)
        basis = None
    # keep the per-location bases of one search, not every one ever built
    if len(_ritz_cache) > 64:
        for k in [k for k in _ritz_cache if k[0] == "ritz"][:32]:
            del _ritz_cache[k]
    _ritz_cache[key] = basis
    return basis


@dataclass
class FitTask:
    """One fit: ``effect`` on ``source`` against ``target`` from ``start``.

    ``stage``: ``"ritz"`` -- fit on the reanalysis (`reanalysis.RitzBasis`;
    exact solves when the effect has none); ``"exact"`` -- polish a start
    (usually a Ritz optimum) with exact solves (`polish`)."""

    source: object
    effect: object
    target: object
    start: dict
    location: object = None
    n_modes: int = 0
    max_nfev: int = MAX_NFEV
    label: str = ""
    stage: str = "ritz"


@dataclass
class FitOutcome:
    """Result of `run_fit_task`.

    values: dict name -> fitted value (SI); chi2, error: residual chi² and
    modal error at the fit; residual (n_residual,); paired_f (n_test,)
    [Hz]; nfev: exact model solutions; n_ritz: reanalysis evaluations;
    at_bound: names of parameters that ended on a bound; ok: False when
    every evaluation failed (message in ``message``); exact: whether chi2 is
    from an exact solution (else from the reanalysis); ritz_gap: largest
    relative difference of a paired frequency between reanalysis and exact
    solution at the reported point (nan when not compared).
    """

    effect: str
    location: object
    values: dict
    chi2: float
    error: float
    residual: np.ndarray = field(repr=False, default=None)
    paired_f: np.ndarray = field(repr=False, default=None)
    nfev: int = 0
    at_bound: tuple = ()
    ok: bool = True
    message: str = ""
    label: str = ""
    exact: bool = True
    n_ritz: int = 0
    ritz_gap: float = float("nan")


class _Problem:
    """One effect (and location) on one subject: search coordinates, bounds, evaluators."""

    def __init__(self, task, subject):
        self.task, self.subject = task, subject
        self.effect, self.target = task.effect, task.target
        self.params = self.effect.parameters
        lo_d, hi_d = self.effect.bounds(subject)
        self.lo = np.array([p.to_search(max(lo_d[p.name], 1e-300) if p.log else lo_d[p.name])
                            for p in self.params])
        self.hi = np.array([p.to_search(hi_d[p.name]) for p in self.params])
        self.n_modes = task.n_modes or n_model_modes(self.target)
        self.failures = []
        self.n_exact = 0
        self.n_ritz = 0

    def values_of(self, u):
        return {p.name: p.from_search(x) for p, x in zip(self.params, u)}

    def natural(self, u):
        return np.array([p.from_search(x) for p, x in zip(self.params, u)])

    def clip(self, u):
        span = self.hi - self.lo
        return np.clip(np.asarray(u, float), self.lo + 1e-9 * span, self.hi - 1e-9 * span)

    def to_u(self, values):
        return self.clip([p.to_search(values[p.name]) for p in self.params])

    def exact(self, u):
        self.n_exact += 1
        try:
            model = self.effect.modify(self.subject, self.values_of(u), self.task.location).model
            return evaluate(model, self.target, self.n_modes)
        except Exception as exc:  # noqa: BLE001 - a failed solve is a bad point, not a crash
            self.failures.append(f"{type(exc).__name__}: {exc}")
            return None

    def ritz(self, basis, u):
        self.n_ritz += 1
        try:
            f, at_s, at_e = basis.modes(self.natural(u), self.n_modes)
            return evaluate_vectors(f, basis_vectors(at_s, at_e, self.target), self.target)
        except Exception as exc:  # noqa: BLE001
            self.failures.append(f"reanalysis {type(exc).__name__}: {exc}")
            return None

    def at_bound(self, u):
        span = self.hi - self.lo
        return tuple(p.name for p, x, a, b, s in zip(self.params, u, self.lo, self.hi, span)
                     if x <= a + 1e-3 * s or x >= b - 1e-3 * s)


def _least_squares(prob, evaluate_at, u0, max_nfev):
    """Bounded least squares of ``evaluate_at(u) -> Evaluation``; (best u, best Evaluation)."""
    seen, best = {}, {"chi2": np.inf}

    def fun(u):
        key = tuple(np.round(u, 12))
        if key in seen:
            return seen[key]
        ev = evaluate_at(u)
        res = ev.residual if ev is not None else np.full(prob.target.n_residual, 1e6)
        seen[key] = res
        if ev is not None and ev.chi2 < best["chi2"]:
            best.update(chi2=ev.chi2, u=np.array(u), ev=ev)
        return res

    try:
        least_squares(fun, u0, bounds=(prob.lo, prob.hi), method="trf", diff_step=DIFF_STEP,
                      max_nfev=max_nfev, x_scale=1.0)
    except Exception as exc:  # noqa: BLE001
        prob.failures.append(f"least_squares: {type(exc).__name__}: {exc}")
    return best.get("u"), best.get("ev")


def _start_point(prob, start, evaluate_at):
    """A start dict, or the best of a list of points (a scan)."""
    if isinstance(start, (list, tuple)):
        scores = []
        for point in start:
            ev = evaluate_at(prob.to_u(point))
            scores.append(ev.chi2 if ev is not None else np.inf)
        start = start[int(np.argmin(scores))]
    return prob.to_u(start)


def _outcome(prob, u, ev, exact, label, gap=float("nan")):
    task = prob.task
    if ev is None:
        return FitOutcome(effect=prob.effect.name, location=task.location,
                          values=prob.values_of(u), chi2=np.inf, error=np.inf, nfev=prob.n_exact,
                          ok=False, message="; ".join(prob.failures[:3]), label=label,
                          exact=exact, n_ritz=prob.n_ritz)
    return FitOutcome(effect=prob.effect.name, location=task.location, values=prob.values_of(u),
                      chi2=float(ev.chi2), error=float(ev.error), residual=ev.residual,
                      paired_f=ev.paired_f, nfev=prob.n_exact, at_bound=prob.at_bound(u),
                      label=label, message="; ".join(prob.failures[:3]), exact=exact,
                      n_ritz=prob.n_ritz, ritz_gap=gap)


def run_fit_task(task):
    """Fit one effect from one start (module docstring).  Runs in workers."""
    from .executors import worker_init
    worker_init()
    subject = load_subject(task.source)
    prob = _Problem(task, subject)
    basis = ritz_basis(task, subject)
    if task.stage == "exact":
        return polish(prob, basis, prob.to_u(task.start))
    if basis is None:   # no reanalysis for this effect: the exact fit
        u0 = _start_point(prob, task.start, prob.exact)
        u, ev = _least_squares(prob, prob.exact, u0, task.max_nfev)
        return _outcome(prob, u if u is not None else u0, ev, True, task.label)

    def fast(u):
        return prob.ritz(basis, u)
    u0 = _start_point(prob, task.start, fast)
    u, ev = _least_squares(prob, fast, u0, MAX_NFEV_RITZ)
    # coarse-to-fine: the residual jumps where modes re-pair, so a fit can stop in a
    # poor basin (seen: 0.53 kg, chi2 1608, beside the true 0.60 kg, chi2 147); on the
    # reanalysis a scan of the whole box costs milliseconds, and its best point starts
    # a second fit
    u_scan = _scan(prob, fast)
    if u_scan is not None and (u is None or not np.allclose(u_scan, u, atol=1e-6)):
        u2, ev2 = _least_squares(prob, fast, u_scan, MAX_NFEV_RITZ)
        if ev2 is not None and (ev is None or ev2.chi2 < ev.chi2):
            u, ev = u2, ev2
    return _outcome(prob, u if u is not None else u0, ev, False, task.label)


def _scan(prob, evaluate_at, n_1d=25, n_2d=7):
    """Best point of a scan of the search box (1 or 2 parameters; None for more):
    log parameters evenly in log10, a linear one that starts at 0 on a geometric
    ladder (a 0.6 kg bracket must not fall between the steps of a 0-10 kg range)."""
    if len(prob.params) > 2:
        return None
    n = n_1d if len(prob.params) == 1 else n_2d
    axes = []
    for p, lo, hi in zip(prob.params, prob.lo, prob.hi):
        if not p.log and lo == 0.0 and hi > 0.0:
            axes.append(np.geomspace(1e-3 * hi, hi, n))
        else:
            axes.append(np.linspace(lo, hi, n))
    best, best_u = np.inf, None
    for point in np.array(np.meshgrid(*axes, indexing="ij")).reshape(len(axes), -1).T:
        u = prob.clip(point)
        ev = evaluate_at(u)
        if ev is not None and ev.chi2 < best:
            best, best_u = ev.chi2, u
    return best_u


def _ritz_jacobian(prob, basis, u, r0):
    """Finite-difference Jacobian of the reanalysis residual at ``u`` (n_res, n_p)."""
    jac = np.zeros((len(r0), len(u)))
    for i in range(len(u)):
        h = DIFF_STEP * max(1.0, abs(u[i]))
        step = h if u[i] + h <= prob.hi[i] else -h
        up = np.array(u, float)
        up[i] += step
        ev = prob.ritz(basis, up)
        if ev is None or len(ev.residual) != len(r0):
            return None
        jac[:, i] = (ev.residual - r0) / step
    return jac


def ritz_gap(f_ritz, f_exact, f_top):
    """Largest relative difference between reanalysis and exact frequencies, mode by
    mode in order, over the modes up to 1.2 ``f_top`` (the measured band)."""
    n = min(len(f_ritz), len(f_exact))
    if n == 0:
        return float("nan")
    a, b = np.asarray(f_ritz[:n]), np.asarray(f_exact[:n])
    sel = b <= 1.2 * f_top
    if not sel.any():
        return float("nan")
    return float(np.max(np.abs(a[sel] / b[sel] - 1.0)))


def polish(prob, basis, u0):
    """Exact solution at ``u0`` (a reanalysis optimum), then up to `N_POLISH`
    Gauss-Newton steps with the reanalysis Jacobian and exact residuals, each kept
    only when the exact chi² falls.  With no reanalysis, or when reanalysis and
    exact frequencies differ by more than `RITZ_GAP_REFIT`, a short exact
    least-squares fit from ``u0`` instead."""
    label = prob.task.label
    ev = prob.exact(u0)
    if ev is None:
        return _outcome(prob, u0, None, True, label)
    gap = float("nan")
    if basis is not None:
        fast = prob.ritz(basis, u0)
        if fast is not None:
            gap = ritz_gap(fast.f_model, ev.f_model, float(np.nanmax(prob.target.f_range[:, 1].tolist()
                                                                      + prob.target.f_test.tolist())))
    if basis is None or not np.isfinite(gap) or gap > RITZ_GAP_REFIT:
        u, ev2 = _least_squares(prob, prob.exact, u0, MAX_NFEV_REFIT)
        if ev2 is not None and ev2.chi2 < ev.chi2:
            u0, ev = u, ev2
        return _outcome(prob, u0, ev, True, label, gap)
    u = np.array(u0, float)
    for _ in range(N_POLISH):
        fast = prob.ritz(basis, u)
        jac = _ritz_jacobian(prob, basis, u, fast.residual) if fast is not None else None
        if jac is None or len(ev.residual) != jac.shape[0]:
            break
        du = np.linalg.lstsq(jac, -ev.residual, rcond=1e-10)[0]
        improved = False
        for scale in (1.0, 0.5):
            u_new = prob.clip(u + scale * du)
            if np.allclose(u_new, u, rtol=0, atol=1e-9):
                break
            ev_new = prob.exact(u_new)
            if ev_new is not None and ev_new.chi2 < ev.chi2:
                gain = ev.chi2 - ev_new.chi2
                u, ev, improved = u_new, ev_new, True
                break
        if not improved or gain < 1e-3 * max(1.0, ev.chi2):
            break
    return _outcome(prob, u, ev, True, label, gap)


# ---------------------------------------------------------------------------
# added-mass location screen

def screen_added_mass(model, result, baseline, target, grids, mass_upper, n_mass=200):
    """Score every candidate GRID with fixed-shape frequency predictions.

    Parameters
    ----------
    model : Model; result : the baseline `ModalResult`; baseline : its `Evaluation`.
    target : `ModalTarget`; grids : candidate GRID ids; mass_upper : kg.

    Returns
    -------
    chi2 (n_grid,) best screened chi² of the frequency residuals, mass (n_grid,) [kg]
    at that chi².
    """
    grids = np.asarray(grids, np.int64)
    idx = model.node_index(grids)
    f_live = np.asarray(result.freq_hz)
    live = np.nonzero(np.isfinite(f_live) & (f_live > 1e-6))[0]
    pairing = baseline.pairing
    chi_rest = 0.0
    if pairing is None or len(pairing.test_index) == 0:
        return np.full(len(grids), np.inf), np.zeros(len(grids))
    ti = pairing.test_index
    mj = live[pairing.model_index]
    f0 = f_live[mj]                                     # (n_pair,)
    phi = result.shapes[mj][:, idx, 0:3]                # (n_pair, n_grid, 3)
    q = (phi ** 2).sum(axis=2)                          # (n_pair, n_grid) [1/kg]
    # log-spaced: a 0.6 kg bracket must not fall between steps of a
    # linear grid over a 10 kg range (seen: the true grid then scored badly)
    masses = np.geomspace(1e-3 * mass_upper, mass_upper, n_mass)
    f = f0[:, None, None] / np.sqrt(1.0 + masses[None, None, :] * q[:, :, None])
    lo, hi = target.f_range[ti, 0], target.f_range[ti, 1]
    ft, sig = target.f_test[ti], target.sigma_f[ti]
    has_range = ~np.isnan(lo)
    d_single = f - ft[:, None, None]
    d_range = np.where(f < lo[:, None, None], f - lo[:, None, None],
                       np.where(f > hi[:, None, None], f - hi[:, None, None], 0.0))
    d = np.where(has_range[:, None, None], d_range, d_single) / sig[:, None, None]
    chi = (d ** 2).sum(axis=0)                          # (n_grid, n_mass)
    unpaired = np.setdiff1d(np.arange(target.n_test), ti)
    chi_rest = float((baseline.residual[unpaired] ** 2).sum()) if len(unpaired) else 0.0
    k = np.argmin(chi, axis=1)
    return chi[np.arange(len(grids)), k] + chi_rest, masses[k]


def mirror_images(model, grids, picks, n_first, tolerance=0.005, min_share=0.8):
    """Indices into ``grids`` of the mirror images of the first ``n_first`` of
    the picked GRIDs ``picks`` (indices into ``grids``).

    A frame is often nearly symmetric about a plane through the middle of its
    bounding box, normal to x, y or z: a plane counts when at least
    ``min_share`` of ``grids`` have a GRID within ``tolerance`` [m] of their
    reflection and every constrained (SPC) GRID's reflection is a constrained
    GRID (a cantilever's free end is not the image of its clamped one).  The
    fixed-shape screen ranks a position and its mirror image
    apart (the baseline's shapes are not symmetric), and frequencies hardly
    tell them apart, so both must be fitted.  Returns the images not already
    in ``picks`` (empty for a frame with no such plane)."""
    from scipy.spatial import cKDTree
    grids = np.asarray(grids, np.int64)
    xyz = model.node_xyz[model.node_index(grids)]
    if len(xyz) < 2:
        return []
    tree = cKDTree(xyz)
    middle = 0.5 * (xyz.min(axis=0) + xyz.max(axis=0))
    fixed = model.node_xyz[np.unique(np.asarray(model.spc_dof, np.int64) // 6)]
    fixed_tree = cKDTree(fixed) if len(fixed) else None
    out = []
    for axis in range(3):
        image = xyz.copy()
        image[:, axis] = 2.0 * middle[axis] - image[:, axis]
        dist, idx = tree.query(image)
        if np.mean(dist <= tolerance) < min_share:
            continue
        if fixed_tree is not None:
            f_image = fixed.copy()
            f_image[:, axis] = 2.0 * middle[axis] - f_image[:, axis]
            if np.max(fixed_tree.query(f_image)[0]) > tolerance:
                continue
        for i in picks[:n_first]:
            j = int(idx[i])
            if dist[i] <= tolerance and j != i and j not in picks and j not in out:
                out.append(j)
    return out


def pick_candidates(model, grids, score, n_pick, spacing):
    """The ``n_pick`` best-scored GRIDs at least ``spacing`` [m] apart
    (mirror-image positions count as distinct: they are far apart)."""
    grids = np.asarray(grids, np.int64)
    order = np.argsort(score)
    xyz = model.node_xyz[model.node_index(grids)]
    chosen = []
    for i in order:
        if not np.isfinite(score[i]):
            break
        if all(np.linalg.norm(xyz[i] - xyz[j]) >= spacing for j in chosen):
            chosen.append(i)
        if len(chosen) >= n_pick:
            break
    return chosen
