"""The FE nodes that carry the occupant's vehicle body (``PARAM,ATBVEH``).

`mount_from_model(model)` reads ``PARAM,ATBVEH,<SET1 id>`` and returns a
`Mount` (or None without the PARAM).  A `Mount` is a rigid-body fit of
its n nodes, RBE3-like in both directions:

* pose: centroid c = mean x_i; rotation R = the Kabsch / polar-decomposition
  rotation minimising sum |R p_i - q_i|^2 with p_i = x_i^0 - c^0 and
  q_i = x_i - c; the vehicle origin o = c + R (o^0 - c^0);
* velocity: the least-squares rigid field v_i ~ v_c + w x q_i:
  v_c = mean v_i, w = J^-1 sum q_i x (v_i - v_c), J = sum (|q_i|^2 I - q_i q_i^T);
* load: a force F and a moment M_c about the centroid become nodal forces
  f_i = F / n + theta x q_i with theta = J^-1 M_c, so that sum f_i = F and
  sum q_i x f_i = M_c exactly (the minimum-norm distribution with equal
  weights).

The nodes must be at least 3 and not collinear (J invertible): a line of
nodes cannot carry a moment about itself by forces alone.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ..errors import ModelError
from ..explicit.kernels import JIT, inv3
from ..occupant.rotations import mm3


def _card_of(model, name, key, value):
    """file:line of the last ``name`` record whose ``key`` field is ``value``."""
    data = getattr(model, "data", None)
    recs = data.records.get(name, []) if data is not None else []
    loc = None
    for rec in recs:
        try:
            if rec[key] == value:
                loc = f"{rec.card.file}:{rec.card.line}"
        except (KeyError, TypeError):
            continue
    return loc or str(model.path)


def integer_param(model, name, expected, minimum=1):
    """(value, file:line) of ``PARAM,<name>,<integer>``; `InputError` naming
    the card and ``expected`` for anything else (or below ``minimum``)."""
    from ..errors import InputError
    v = model.param(name)
    where = _card_of(model, "PARAM", "N", name)
    try:
        k = int(v)
        if float(v) != k or k < minimum:
            raise ValueError
    except (TypeError, ValueError):
        raise InputError(f"{where}: PARAM,{name} field 3: expected {expected}, "
                         f"found {v!r}") from None
    return k, where


def _inertia_like(q):
    return np.eye(3) * np.einsum("ij,ij->", q, q) - q.T @ q


@njit(**JIT)
def _inv_inertia_like(q):
    """J^-1 for J = sum (|q_i|^2 I - q_i q_i^T) (3 x 3, symmetric)."""
    j = np.zeros((3, 3))
    for i in range(q.shape[0]):
        qq = q[i, 0] * q[i, 0] + q[i, 1] * q[i, 1] + q[i, 2] * q[i, 2]
        for a in range(3):
            j[a, a] += qq
            for b in range(3):
                j[a, b] -= q[i, a] * q[i, b]
    out = np.empty((3, 3))
    inv3(j, out)
    return out


@njit(**JIT)
def _mat_vec(a, x):
    """a (3, 3) @ x (3,) by loops (no BLAS call)."""
    y = np.empty(3)
    for i in range(3):
        y[i] = a[i, 0] * x[0] + a[i, 1] * x[1] + a[i, 2] * x[2]
    return y


@njit(**JIT)
def _kabsch_svd(h):
    """The rotation R minimising sum |R p_i - q_i|^2 for H = sum p_i q_i^T
    by the SVD H = U S V^T: R = V diag(1, 1, det) U^T (a reflection avoided)."""
    u, _, vt = np.linalg.svd(h)
    r = vt.T @ u.T
    if np.linalg.det(r) <= 0:
        dm = np.eye(3)
        dm[2, 2] = -1.0
        r = vt.T @ dm @ u.T
    return r


@njit(**JIT)
def _kabsch(h):
    """`_kabsch_svd`'s R for H = sum p_i q_i^T: with det H > 0 it is the
    orthogonal polar factor of H^T (H^T = V S U^T = (V U^T)(U S U^T)), found
    by the scaled Newton iteration X <- (g X + X^-T / g) / 2 (quadratic
    convergence, ~8 iterations of a 3 x 3 inverse); the SVD otherwise (a
    degenerate or reflected H), or if the iteration does not converge."""
    x = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            x[i, j] = h[j, i]
    xi = np.empty((3, 3))
    change = np.inf
    for it in range(50):
        det = inv3(x, xi)
        if not det > 0.0:
            return _kabsch_svd(h)
        # determinant scaling while far from orthogonal (speeds the first steps)
        g = abs(det) ** (-1.0 / 3.0) if change > 1e-2 else 1.0
        change = 0.0
        for i in range(3):
            for j in range(3):
                new = 0.5 * (g * x[i, j] + xi[j, i] / g)
                change += (new - x[i, j]) ** 2
                x[i, j] = new
        if change < 1e-20:          # |dX| < 1e-10: quadratic, the error left is ~1e-20
            return x
    return _kabsch_svd(h)


@njit(**JIT)
def _fit(x, v, idx, p0, o_rel, rot0):
    """Pose and rigid velocity of the nodes ``idx`` (module doc): (c, R,
    origin, q, v_c, w, v_origin, R rot0)."""
    n = idx.shape[0]
    c = np.zeros(3)
    vc = np.zeros(3)
    for i in range(n):
        for d in range(3):
            c[d] += x[idx[i], d]
            vc[d] += v[idx[i], d]
    c /= n
    vc /= n
    q = np.empty((n, 3))
    h = np.zeros((3, 3))                  # H = p0^T q
    for i in range(n):
        for d in range(3):
            q[i, d] = x[idx[i], d] - c[d]
        for a in range(3):
            for d in range(3):
                h[a, d] += p0[i, a] * q[i, d]
    r = _kabsch(h)
    ro = _mat_vec(r, o_rel)
    o = np.empty(3)
    for d in range(3):           # loops, not c + ...: no broadcasting code (cold compile)
        o[d] = c[d] + ro[d]
    m = np.zeros(3)
    for i in range(n):
        a0 = v[idx[i], 0] - vc[0]
        a1 = v[idx[i], 1] - vc[1]
        a2 = v[idx[i], 2] - vc[2]
        m[0] += q[i, 1] * a2 - q[i, 2] * a1
        m[1] += q[i, 2] * a0 - q[i, 0] * a2
        m[2] += q[i, 0] * a1 - q[i, 1] * a0
    w = _mat_vec(_inv_inertia_like(q), m)
    oc0, oc1, oc2 = o[0] - c[0], o[1] - c[1], o[2] - c[2]
    vo = np.empty(3)
    vo[0] = vc[0] + (w[1] * oc2 - w[2] * oc1)
    vo[1] = vc[1] + (w[2] * oc0 - w[0] * oc2)
    vo[2] = vc[2] + (w[0] * oc1 - w[1] * oc0)
    return c, r, o, q, vc, w, vo, mm3(r, rot0)


@njit(**JIT)
def _distribute(force, moment_c, q, out):
    """out (n, 3) = force / n + theta x q_i, theta = J^-1 moment_c."""
    n = q.shape[0]
    th = _mat_vec(_inv_inertia_like(q), moment_c)
    for i in range(n):
        out[i, 0] = force[0] / n + th[1] * q[i, 2] - th[2] * q[i, 1]
        out[i, 1] = force[1] / n + th[2] * q[i, 0] - th[0] * q[i, 2]
        out[i, 2] = force[2] / n + th[0] * q[i, 1] - th[1] * q[i, 0]
    return out


@njit(cache=True, nogil=True)
def _power(f_nodes, v, idx):
    """sum_i f_i . v[idx_i] [W]."""
    p = 0.0
    for i in range(idx.shape[0]):
        for d in range(3):
            p += f_nodes[i, d] * v[idx[i], d]
    return p


class Mount:
    """Rigid-body fit of the nodes ``idx`` (dense indices) whose positions at
    t = 0 are ``x0`` (n_node, 3); ``origin0`` (3,) and ``rot0`` (3, 3) the
    vehicle frame at t = 0 (basic).  The fit, the distribution and the
    work are compiled (small kernels: they run every coupled cycle)."""

    def __init__(self, idx, x0, origin0, rot0, set_id=None):
        self.idx = np.asarray(idx, dtype=np.int64)
        self.set_id = set_id
        xs = np.asarray(x0, float)[self.idx]
        self.c0 = xs.mean(axis=0)
        self.p0 = np.ascontiguousarray(xs - self.c0)
        self.o_rel = np.asarray(origin0, float) - self.c0
        self.rot0 = np.ascontiguousarray(np.asarray(rot0, float))

    @property
    def n(self):
        return len(self.idx)

    def fit(self, x, v):
        """(c, R, origin, q, v_c, w, v_origin, R rot0) of the positions ``x``
        and velocities ``v`` (n_node, 3): `pose` and `velocity` in one call,
        with the origin's velocity v_c + w x (origin - c) and the vehicle axes."""
        return _fit(x, v, self.idx, self.p0, self.o_rel, self.rot0)

    def pose(self, x):
        """(c, R, origin, q) of the current positions ``x`` (n_node, 3)."""
        c, r, o, q = _fit(x, x, self.idx, self.p0, self.o_rel, self.rot0)[:4]
        return c, r, o, q

    def velocity(self, q, v):
        """(v_c, w): least-squares rigid velocity of the nodal velocities ``v``
        (n_node, 3) about the centroid, ``q`` from `pose`."""
        vs = v[self.idx]
        vc = vs.mean(axis=0)
        w = np.linalg.solve(_inertia_like(q), np.cross(q, vs - vc).sum(axis=0))
        return vc, w

    def distribute(self, force, moment_c, q, out=None):
        """(n, 3) nodal forces with resultant ``force`` and moment ``moment_c``
        about the centroid (``q`` from `pose`), into ``out`` if given."""
        out = np.empty((self.n, 3)) if out is None else out
        return _distribute(np.asarray(force, float), np.asarray(moment_c, float), q, out)

    def power(self, f_nodes, v):
        """W: the work rate of the nodal forces ``f_nodes`` (n, 3) on ``v``."""
        return _power(f_nodes, v, self.idx)


def mount_from_model(model, origin0, rot0, x0=None):
    """The `Mount` named by ``PARAM,ATBVEH,<SET1 id>`` of ``model`` (None
    without that PARAM); `ModelError` with file:line for a bad value, a
    missing or empty SET1, an unknown GRID, or fewer than 3 non-collinear
    nodes."""
    v = model.param("ATBVEH")
    if v is None and "ATBVEH" not in model.params:
        return None
    ploc = _card_of(model, "PARAM", "N", "ATBVEH")
    try:
        sid = int(v)
        if float(v) != sid:
            raise ValueError
    except (TypeError, ValueError):
        raise ModelError(f"PARAM ATBVEH ({ploc}): expected the id of a SET1 of GRIDs, "
                         f"found {v!r}") from None
    if sid not in model.sets:
        raise ModelError(f"PARAM ATBVEH ({ploc}): SET1 {sid} is not in the deck (it names the "
                         "GRIDs that carry the occupant's vehicle)")
    sloc = _card_of(model, "SET1", "SID", sid)
    ids = np.unique(np.asarray(model.sets[sid], dtype=np.int64))
    if ids.size == 0:
        raise ModelError(f"SET1 {sid} ({sloc}), named by PARAM ATBVEH ({ploc}), is empty")
    try:
        idx = np.atleast_1d(model.node_index(ids))
    except ModelError as err:
        raise ModelError(f"SET1 {sid} ({sloc}), named by PARAM ATBVEH ({ploc}): {err}") from None
    xm = model.node_xyz[idx]
    q = xm - xm.mean(axis=0)
    ev = np.linalg.eigvalsh(_inertia_like(q)) if len(idx) >= 3 else np.zeros(3)
    if len(idx) < 3 or ev[0] <= 1e-9 * max(ev[-1], 1e-300):
        raise ModelError(f"SET1 {sid} ({sloc}), named by PARAM ATBVEH ({ploc}): the vehicle "
                         f"needs at least 3 GRIDs that are not on one line (found {len(idx)}"
                         f"{'' if len(idx) < 3 else ', collinear'})")
    return Mount(idx, model.node_xyz if x0 is None else x0, origin0, rot0, set_id=sid)
