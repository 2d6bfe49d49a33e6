"""Model -> modes -> paired residuals against a `ModalTarget`.

Contract
--------
`evaluate(model, target)` solves the model's modes (`bajadyn.modal`),
pairs them with the measured modes (as compare does,
`bajadyn.compare.modes.pair_modes` on the target's basis; identified modes by
`likelihood_pairing`, below), computes `modal_error`, and returns the residual
vector of the fit:

* one frequency residual per measured mode: ``(f_model - f_test) /
  sigma_f`` (0 inside a measured range, the distance to the range
  outside it); an unpaired measured mode counts ``f_test / sigma_f``
  (100 %, as in the error);
* with measured vectors, one residual per measured component
  (`ModalTarget` docstring); on the ``"identified"`` basis the fitted
  amplitudes only pair modes (`likelihood_pairing`) and add no residual.

The pairing is recomputed at every evaluation, so modes re-pair as the
parameters change.  On the ``"identified"`` basis it is not compare's
pairing but the assignment of most likelihood (`likelihood_pairing`):
compare's gate (whitened MAC >= 0.6) and its weak frequency term let a mode
seen in two channels jump between a partner 1 % away and one 40 % away as a
parameter moved by 5 %, which made chi2 jump by thousands and stopped the
fits in false minima (the CalculiX support case: kt 3.9e5 N/m, chi2 1585,
instead of 5.1e5 and 12.8).  The reported errors stay compare's
(`bajadyn.diagnose.command.with_compare_errors`).
"""
from dataclasses import dataclass

import numpy as np

from ..compare.modes import driving_point_residues, modal_error, pair_identified, pair_modes
from ..modal import solve_modes

UNPAIRED_ERROR = 1.0


def n_model_modes(target):
    """How many model modes to solve for a target (identified modes: every candidate
    partner of `bajadyn.compare.modes.pair_identified` in the baseline, plus 4)."""
    if target.basis == "identified" and target.reading is not None and target.reading.n_model:
        return int(max(10, target.reading.n_model))
    return int(max(10, target.n_test + 6))


def component_values(model, shapes, grids, dirs, rot):
    """Model shapes at measured components: (n_comp, n_mode)."""
    if len(grids) == 0:
        return np.zeros((0, shapes.shape[0]))
    idx = model.node_index(np.asarray(grids, np.int64))
    trans = np.einsum("mcd,cd->cm", shapes[:, idx, 0:3], dirs)
    rots = np.einsum("mcd,cd->cm", shapes[:, idx, 3:6], dirs)
    return np.where(np.asarray(rot, bool)[:, None], rots, trans)


@dataclass(frozen=True, eq=False)
class Evaluation:
    """Result of `evaluate`.

    residual (n_residual,); chi2 = sum residual²; error: the modal error of
    docs/compare.md; per_mode (n_test,); f_model (n_model,) [Hz];
    paired_f (n_test,) model frequency paired with each test mode (nan if
    unpaired); pairing: `ModePairing`; mac (n_test,) similarity of the pairs
    (nan unpaired).
    """

    residual: np.ndarray
    chi2: float
    error: float
    per_mode: np.ndarray
    f_model: np.ndarray
    paired_f: np.ndarray
    pairing: object
    similarity: np.ndarray


def model_vectors(model, result, target):
    """Model vectors on the target's basis ((n_comp, n_mode) or None)."""
    if target.basis == "frequency" or target.vectors is None:
        return None
    at_sensor = component_values(model, result.shapes, target.comp_grid, target.comp_dir, target.comp_rot)
    at_exc = component_values(model, result.shapes, target.exc_grid, target.exc_dir, target.exc_rot) \
        if target.basis in ("amplitude", "identified") else None
    return basis_vectors(at_sensor, at_exc, target)


def basis_vectors(at_sensor, at_exc, target):
    """Pairing vectors from the shapes at the sensor (and excitation) components."""
    if target.basis == "frequency" or target.vectors is None:
        return None
    if target.basis == "shape":
        return at_sensor
    return driving_point_residues(at_sensor, at_exc)


def pair_by_frequency(f_test, f_model, ratio_window=(0.5, 2.0)):
    """Pairing by frequency alone, minimising ``sum ln(f_model / f_test)^2``.

    compare's frequency basis minimises the sum of ``|ln ratio|``, which
    ties whenever two model modes lie on the same side of two test modes
    (both assignments cost the same), so the pairing would flip between
    fit iterations; the squared cost keeps the order and is unique.  A test
    mode stays unpaired when no model mode is within ``ratio_window``.
    """
    from scipy.optimize import linear_sum_assignment

    from ..compare.modes import ModePairing
    f_test = np.asarray(f_test, float)
    f_model = np.asarray(f_model, float)
    lr = np.log(f_model[None, :] / f_test[:, None])
    allowed = (lr >= np.log(ratio_window[0])) & (lr <= np.log(ratio_window[1]))
    cost = np.where(allowed, lr ** 2, 1e6)
    n_test = len(f_test)
    dummy = np.full((n_test, n_test), 1e6)
    np.fill_diagonal(dummy, np.log(ratio_window[1]) ** 2)
    rows, cols = linear_sum_assignment(np.hstack([cost, dummy]))
    keep = np.array([c < len(f_model) and allowed[r, c] for r, c in zip(rows, cols)], bool)
    ti, mi = rows[keep].astype(np.int64), cols[keep].astype(np.int64)
    order = np.argsort(ti)
    ti, mi = ti[order], mi[order]
    return ModePairing(test_index=ti, model_index=mi, similarity=np.ones(len(ti)), basis="frequency",
                       unpaired_test=np.setdiff1d(np.arange(n_test), ti).astype(np.int64),
                       unpaired_model=np.setdiff1d(np.arange(len(f_model)), mi).astype(np.int64),
                       similarity_matrix=np.ones((n_test, len(f_model))))


def frequency_residuals(target, f_model):
    """(n_test, n_model): ``(f_model - f_test) / sigma_f`` for every pair (the
    distance to a measured range outside it, 0 inside)."""
    f_model = np.asarray(f_model, float)[None, :]
    lo, hi = target.f_range[:, 0:1], target.f_range[:, 1:2]
    d = np.where(np.isnan(lo), f_model - target.f_test[:, None],
                 np.where(f_model < lo, f_model - lo, np.where(f_model > hi, f_model - hi, 0.0)))
    return d / target.sigma_f[:, None]


def amplitude_information(amplitude, weights):
    """(n_test,): ``sum_c (x_c / sigma_c)^2`` of each measured mode's amplitudes
    (nan = not read): the chi2 a whitened amplitude vector has to lose, so that
    ``info (1 - MAC_w)`` is its residual after the best scale of a model vector."""
    x = np.nan_to_num(np.asarray(amplitude, float)) * np.asarray(weights, float)
    return (x ** 2).sum(axis=0)


def likelihood_pairing(target, f_model, similarity, information, ratio_window=(0.5, 2.0),
                       residuals=None):
    """The pairing of a fit on identified modes: the one-to-one assignment of
    least ``sum r_f^2 + info (1 - MAC_w)`` over the pairs plus ``(UNPAIRED_ERROR
    f / sigma_f)^2`` per unpaired measured mode.

    ``r_f`` is the pair's frequency residual (`frequency_residuals`) and
    ``info (1 - MAC_w)`` the chi2 of the measured amplitudes left after the
    best-scaled model amplitudes (``MAC_w`` compare's whitened similarity,
    `bajadyn.compare.modes.pair_identified`; `amplitude_information`): the
    negative log-likelihood of both readings of the mode, with the pairing as
    the unknown.  Unlike compare's rule (a hard gate at MAC 0.6, then
    ``1 - MAC + 0.5 |ln ratio|``) the cost is continuous in the model, so
    chi2 does not jump when a weakly seen mode's MAC crosses a gate, and a
    frequency 40 % off is not bought with a MAC 0.15 higher on two channels.
    Model/test ratios outside ``ratio_window`` are not paired (as compare).
    Continuous as far as ``similarity`` is: `pair_identified`'s own gates (a
    model mode predicted below half the threshold at the needed sensors gets
    MAC 0; the strike forces re-estimated from the pairs above MAC 0.8) can
    still move a MAC abruptly, and chi2 then by up to that mode's ``info``.
    Non-finite similarities or informations count as no similarity.
    ``residuals``: `frequency_residuals` of these modes when the caller has them.
    """
    from scipy.optimize import linear_sum_assignment

    from ..compare.modes import ModePairing
    f_model = np.asarray(f_model, float)
    n_test, n_model = target.n_test, len(f_model)
    ratio = np.log(f_model[None, :] / target.f_test[:, None])
    allowed = (ratio >= np.log(ratio_window[0])) & (ratio <= np.log(ratio_window[1]))
    sim = np.nan_to_num(np.asarray(similarity, float), nan=0.0, posinf=0.0, neginf=0.0)
    info = np.nan_to_num(np.asarray(information, float), nan=0.0, posinf=1e12)
    if residuals is None:
        residuals = frequency_residuals(target, f_model)
    cost = residuals ** 2 + info[:, None] * (1.0 - sim)
    forbidden = 1e300
    cost = np.where(allowed, cost, forbidden)
    dummy = np.full((n_test, n_test), forbidden)
    np.fill_diagonal(dummy, (UNPAIRED_ERROR * target.f_test / target.sigma_f) ** 2)
    rows, cols = linear_sum_assignment(np.hstack([cost, dummy]))
    keep = cols < n_model
    keep[keep] = allowed[rows[keep], cols[keep]]
    ti, mi = rows[keep].astype(np.int64), cols[keep].astype(np.int64)
    order = np.argsort(ti)
    ti, mi = ti[order], mi[order]
    free_t, free_m = np.ones(n_test, bool), np.ones(n_model, bool)
    free_t[ti], free_m[mi] = False, False
    return ModePairing(test_index=ti, model_index=mi, similarity=sim[ti, mi], basis="amplitude",
                       unpaired_test=np.flatnonzero(free_t).astype(np.int64),
                       unpaired_model=np.flatnonzero(free_m).astype(np.int64),
                       similarity_matrix=sim)


def evaluate_modes(model, result, target):
    """`Evaluation` of already solved modes."""
    return evaluate_vectors(result.freq_hz, model_vectors(model, result, target), target)


def evaluate_vectors(freq_hz, vecs, target):
    """`Evaluation` of frequencies (n_mode,) [Hz] and pairing vectors (n_comp, n_mode) or None."""
    f_all = np.asarray(freq_hz, float)
    live = np.isfinite(f_all) & (f_all > 1e-6)
    f_model = f_all[live]
    if vecs is not None:
        vecs = vecs[:, live]
    r_all = frequency_residuals(target, f_model)        # (n_test, n_model), every pair
    if len(f_model) == 0:
        pairing = None
        paired_j = np.full(target.n_test, -1)
    elif vecs is None:
        pairing = pair_by_frequency(target.f_test, f_model)
    elif target.basis == "identified":
        rd = target.reading
        ip = pair_identified(target.f_test, target.vectors, rd.seen, rd.noise_floor, f_model,
                             vecs, rd.unit_peak(f_model), rd.snr_min, rd.need,
                             amplitude_sigma=rd.amplitude_sigma)
        pairing = likelihood_pairing(target, f_model, ip.pairing.similarity_matrix,
                                     amplitude_information(target.vectors, ip.weights),
                                     residuals=r_all)
    else:
        pairing = pair_modes(target.f_test, f_model, target.vectors, vecs, basis=target.basis)
    if pairing is not None:
        paired_j = np.full(target.n_test, -1)
        paired_j[pairing.test_index] = pairing.model_index
    res_f = np.empty(target.n_test)
    paired_f = np.full(target.n_test, np.nan)
    similarity = np.full(target.n_test, np.nan)
    for i in range(target.n_test):
        j = paired_j[i]
        if j < 0:
            res_f[i] = UNPAIRED_ERROR * target.f_test[i] / target.sigma_f[i]
            continue
        paired_f[i] = f_model[j]
        res_f[i] = r_all[i, j]
    if pairing is not None:
        similarity[pairing.test_index] = pairing.similarity
    parts = [res_f]
    if vecs is not None and target.basis != "identified":
        for i in range(target.n_test):
            measured = np.isfinite(target.vectors[:, i])
            n_c = int(measured.sum())
            if n_c == 0:
                continue
            x = target.vectors[measured, i]
            if target.basis == "amplitude":
                x = np.abs(x)
            x = x / max(np.linalg.norm(x), 1e-300)
            j = paired_j[i]
            if j < 0:
                parts.append(x * np.sqrt(n_c) / target.shape_scatter)
                continue
            a = vecs[measured, j]
            if target.basis == "amplitude":
                a = np.abs(a)
            na = np.linalg.norm(a)
            a = a / na if na > 0 else a
            alpha = float(a @ x)
            parts.append((x - alpha * a) * np.sqrt(n_c) / target.shape_scatter)
    residual = np.concatenate(parts)
    if pairing is None:
        err = UNPAIRED_ERROR
        per_mode = np.full(target.n_test, UNPAIRED_ERROR)
    else:
        me = modal_error(target.f_test, f_model, pairing, target.ranges, UNPAIRED_ERROR)
        err, per_mode = me.error, me.per_mode
    return Evaluation(residual=residual, chi2=float(residual @ residual), error=float(err),
                      per_mode=per_mode, f_model=f_model, paired_f=paired_f, pairing=pairing,
                      similarity=similarity)


@dataclass(frozen=True, eq=False)
class Modes:
    """The lowest modes: freq_hz (n,) [Hz]; shapes (n, n_node, 6) in basic, unit modal mass."""

    freq_hz: np.ndarray
    shapes: np.ndarray


def fast_modes(model, n_modes):
    """The lowest ``n_modes`` modes, without the extras of `solve_modes`.

    The same assembly, reduction (rigid elements, SPC, AUTOSPC) and
    shift-invert Lanczos as `bajadyn.modal.solve_modes` (shift ``-max((2 pi
    1 Hz)^2, 1e-8 max(diag K / diag M))``), but no effective masses, no
    range growth and no sign normalisation: the diagnosis needs
    frequencies and shapes many times.  Small models (a dense solve in
    `solve_modes`) go through `solve_modes` itself.
    """
    import scipy.sparse.linalg as spla

    from ..modal import assembly
    from ..modal.solve import DENSE_LIMIT

    k, m = assembly.assemble(model, assembly.mass_kind(model))
    red = assembly.reduce(model, k, m)
    n_a = len(red.dof)
    n_mass = int(np.count_nonzero(red.m.diagonal() > 0))
    if n_a <= DENSE_LIMIT or n_modes + 2 >= min(n_a, n_mass) - 2:
        res = solve_modes(model, n_modes=n_modes)
        return Modes(freq_hz=np.asarray(res.freq_hz), shapes=np.asarray(res.shapes))
    lam, phi, _ = lanczos(red.k, red.m, n_modes, red.dof)
    full = red.t @ phi                                   # (n_dof, n_mode), nodal frames
    g = assembly.frame_transform(model)
    if g is not None:
        full = g @ full
    shapes = full.T.reshape(len(lam), model.n_node, 6)
    freq = np.sign(lam) * np.sqrt(np.abs(lam)) / (2.0 * np.pi)
    return Modes(freq_hz=freq, shapes=shapes)


def _shift(k, m, dof):
    """The modal solver's shift when it exposes one (`bajadyn.modal.solve.shift`: from the
    translations only, safe for free-free models), else ``-max((2 pi 1 Hz)^2, 1e-8 max(diag
    K / diag M))``."""
    try:
        from ..modal.solve import shift
        return float(shift(k, m, dof))
    except (ImportError, TypeError):
        dk, dm = np.abs(k.diagonal()), np.abs(m.diagonal())
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(dm > 0, dk / dm, 0.0)
        return -max((2.0 * np.pi) ** 2, 1e-8 * float(ratio.max()))


def lanczos(k, m, n_modes, dof=None):
    """Lowest ``n_modes`` of ``k phi = lam m phi`` (sparse, analysis set; ``dof`` its global
    dofs) by shift-invert Lanczos (`_shift`); returns (lam (n,) ascending, phi (n_a, n) unit
    modal mass, the `splu` of ``k - sigma m``)."""
    import scipy.sparse.linalg as spla
    n_a = k.shape[0]
    sigma = _shift(k, m, dof)
    lu = spla.splu((k - sigma * m).tocsc())
    op = spla.LinearOperator(k.shape, matvec=lu.solve, dtype=np.float64)
    v0 = lu.solve(m @ np.random.default_rng(0).standard_normal(n_a))
    lam, phi = spla.eigsh(k, n_modes, m, sigma=sigma, which="LM", OPinv=op, v0=v0,
                          ncv=min(max(2 * n_modes + 1, 20), n_a - 1))
    order = np.argsort(lam)
    return lam[order], phi[:, order], lu


def solve(model, target, n_modes=None):
    """The model's modes for this target (`fast_modes`)."""
    return fast_modes(model, n_modes or n_model_modes(target))


def evaluate(model, target, n_modes=None):
    """Solve and evaluate (module docstring)."""
    return evaluate_modes(model, solve(model, target, n_modes), target)


def modes_below(model, f_max, n_guess):
    """Every mode below ``f_max`` [Hz] as a `bajadyn.modal.ModalResult` (the fields
    compare reads: frequencies, shapes, node ids), by `fast_modes` with ``n_guess``
    modes, grown until the highest solved mode is above ``f_max``."""
    from ..modal.solve import ModalResult
    n = max(int(n_guess), 4)
    n_limit = 6 * model.n_node
    while True:
        m = fast_modes(model, n)
        f = np.asarray(m.freq_hz)
        if f[-1] > f_max or n >= n_limit or len(f) < n:
            break
        n = min(2 * n, n_limit)
    keep = f <= f_max
    k = int(keep.sum())
    z = np.zeros((k, 6))
    return ModalResult(freq_hz=f[keep], eigenvalue=(2 * np.pi * f[keep]) ** 2 * np.sign(f[keep]),
                       shapes=np.asarray(m.shapes)[keep], generalized_mass=np.ones(k),
                       participation=z, effective_mass=z, effective_mass_fraction=z,
                       total_mass=np.zeros(6), ref_point=np.zeros(3),
                       node_id=np.asarray(model.node_id), dof=np.zeros(0, np.int64),
                       autospc=np.zeros(0, np.int64), mass="diagnose")
