"""FE nodes against the occupant's contact ellipsoids (the deck's CONTACT cards).

Masters are occupant segments (their own B.2 contact ellipsoid, index =
segment index); slaves are FE nodes.  Per cycle, with the FE positions x^n,
the FE velocities v^{n-1/2} and the segments' poses and velocities at t^n
(solver.md §2.5):

* segment frame: centre c = x_s + R_s e_c, axes Q = R_s E (e_c, E the
  ellipsoid's centre and axes in segment axes); a node is at
  p = Q^T (x - c); shape g = sum |p_i / a_i|^n (n the ATB power, 2 for an
  ellipsoid); a node is in contact when g < 1;
* outward normal N_i = sign(p_i) |p_i|^{n-1} / a_i^n, penetration
  delta = (g^{(n-1)/n} - g) / |N| (exact for a sphere, first order
  otherwise), world normal nhat = Q N / |N|;
* bounding box per segment (the ellipsoid's world box; for n > 2 a cube of
  half-width max a_i sqrt 3): nodes outside are skipped before any pow;
* penetration check (PEN = DISTANCE): a node deeper than PENV is released
  from that CONTACT for the rest of the run (the thesis' remedy for spikes);
* normal force on the node, along +nhat:
    PENALTY  f_n = k delta - c v_n,
    ATB      f_n = F(delta_max) delta / sum delta - c v_n, F the .ain E-card
             function of the total force vs the segment's largest
             penetration, with the R/G unloading law of the occupant's
             contacts (`contact_normal_force`, history per segment pair),
    c = 2 zeta sqrt(k m_node) (k = the secant F / sum delta for ATB),
    v_n = (v_node - v_b) . nhat, v_b the segment's velocity at the contact
    point x + delta nhat; f_n >= 0;
* friction (Dytran, thesis eq. 4.1): mu = mu_k + (mu_s - mu_k) e^{-beta |v_t|},
  v_t the slip velocity.  Default (CONTLAW VREG blank): stick-slip with an
  elastic tangential spring per (slave node, master segment) pair of the
  normal stiffness, return-mapped onto |f_t| <= mu f_n (LS-DYNA / Dytran
  penalty friction; `_node_force`): a tangential load below mu f_n is held
  by a finite stretch (f_t / k), so a body below the friction angle stays
  put instead of creeping; sliding, |f_t| = mu f_n against the slip.
  With VREG given: the regularised law (ATB PLSEGF, magnitude mu f_n
  x (2 - x), x = |v_t| / v_reg below v_reg), v_reg raised to
  mu f_n dt / m_node where needed (below v_reg it is a damper of
  coefficient mu f_n / v_reg, explicitly unstable on a light node beyond
  m / dt: found with a belt, whose nodes chattered in an odd-even mode);
  a load below the limit then creeps at a speed of order v_reg;
* the segment gets -f at the node's position: F_s = -sum f, moment about its
  CG M_s = -sum (x - x_s) x f, so linear and angular momentum are exchanged
  exactly (the moment arm is the node, not the contact point: the couple
  delta nhat x f_t would otherwise be lost).

Contact is off before TSTART and after TEND.  SIDE TOP and BOTH act the
same (the masters are closed surfaces; a node is pushed out through the
nearest side).  Kernels take arrays; the `FEContact` object holds them.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..errors import InputError
from ..explicit.kernels import JIT
from ..occupant.contact import contact_normal_force
from ..occupant.functions import eval_func, virgin_work

__all__ = ["FEContact", "fe_contact_forces"]

LAW_PENALTY, LAW_ATB = 0, 1


@njit(cache=True, nogil=True)
def _frame(s, e, body_pos, body_rot, ell_center, ell_rot, cw, qw):
    """World centre cw and axes qw of segment s's ellipsoid e."""
    r = body_rot[s]
    for i in range(3):
        cw[i] = body_pos[s, i] + r[i, 0] * ell_center[e, 0] + r[i, 1] * ell_center[e, 1] \
            + r[i, 2] * ell_center[e, 2]
        for j in range(3):
            qw[i, j] = r[i, 0] * ell_rot[e, 0, j] + r[i, 1] * ell_rot[e, 1, j] \
                + r[i, 2] * ell_rot[e, 2, j]


@njit(cache=True, nogil=True)
def _box(qw, semi, power, half):
    if power == 2.0:
        for i in range(3):
            half[i] = math.sqrt((qw[i, 0] * semi[0]) ** 2 + (qw[i, 1] * semi[1]) ** 2
                                + (qw[i, 2] * semi[2]) ** 2)
    else:
        r = max(semi[0], max(semi[1], semi[2])) * math.sqrt(3.0)
        for i in range(3):
            half[i] = r


@njit(cache=True, nogil=True)
def _penetration(xi, cw, qw, semi, power, half, nrm):
    """Penetration (> 0) of point xi into the ellipsoid and the world
    outward normal in ``nrm``; -1 outside the box or the surface.  No
    allocations: this runs for every candidate node."""
    d0 = xi[0] - cw[0]; d1 = xi[1] - cw[1]; d2 = xi[2] - cw[2]
    if abs(d0) > half[0] or abs(d1) > half[1] or abs(d2) > half[2]:
        return -1.0
    p0 = qw[0, 0] * d0 + qw[1, 0] * d1 + qw[2, 0] * d2
    p1 = qw[0, 1] * d0 + qw[1, 1] * d1 + qw[2, 1] * d2
    p2 = qw[0, 2] * d0 + qw[1, 2] * d1 + qw[2, 2] * d2
    a0, a1, a2 = semi[0], semi[1], semi[2]
    if power == 2.0:
        g = (p0 / a0) ** 2 + (p1 / a1) ** 2 + (p2 / a2) ** 2
        if g >= 1.0:
            return -1.0
        n0 = p0 / (a0 * a0); n1 = p1 / (a1 * a1); n2 = p2 / (a2 * a2)
        ng = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        if ng < 1e-300:
            return -1.0
        delta = (math.sqrt(g) - g) / ng
    else:
        g = abs(p0 / a0) ** power + abs(p1 / a1) ** power + abs(p2 / a2) ** power
        if g >= 1.0:
            return -1.0
        n0 = math.copysign(abs(p0) ** (power - 1.0) / a0 ** power, p0)
        n1 = math.copysign(abs(p1) ** (power - 1.0) / a1 ** power, p1)
        n2 = math.copysign(abs(p2) ** (power - 1.0) / a2 ** power, p2)
        ng = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        if ng < 1e-300:
            return -1.0
        delta = (g ** ((power - 1.0) / power) - g) / ng
    for i in range(3):
        nrm[i] = (qw[i, 0] * n0 + qw[i, 1] * n1 + qw[i, 2] * n2) / ng
    return delta


@njit(cache=True, nogil=True)
def _node_force(xi, vi, mi, delta, nrm, fn_el, k_eff, zeta, mus, muk, beta, vreg, dt, s,
                body_pos, body_rot, body_vel, body_omega, ft_store, commit, f):
    """Force on one node (normal elastic part ``fn_el`` given) into f (3,);
    returns the normal magnitude.

    Friction, ``vreg`` <= 0 (CONTLAW VREG blank): stick-slip with an elastic
    tangential spring of the normal stiffness ``k_eff`` (return mapping, as
    LS-DYNA / Dytran penalty friction): the stored tangential force
    ``ft_store`` (3,), kept in the segment's axes so that it turns with the
    segment, is projected onto the current tangent plane (its magnitude
    kept), loaded by -k_eff v_t dt and damped by the normal's c v_t; where
    that exceeds mu f_n it slides at mu f_n along it.  A load below the
    friction limit is held by the spring's finite stretch: no creep.
    Stored only when ``commit``.

    ``vreg`` > 0: regularised Coulomb (ATB PLSEGF): below ``vreg`` a
    viscous term of coefficient mu f_n / v_reg, kept explicitly stable on
    the node (coefficient dt / m <= 1) by raising v_reg to mu f_n dt / m;
    a load below the limit creeps at a speed of order v_reg."""
    rx = xi[0] + delta * nrm[0] - body_pos[s, 0]
    ry = xi[1] + delta * nrm[1] - body_pos[s, 1]
    rz = xi[2] + delta * nrm[2] - body_pos[s, 2]
    w = body_omega[s]
    vr0 = vi[0] - (body_vel[s, 0] + w[1] * rz - w[2] * ry)
    vr1 = vi[1] - (body_vel[s, 1] + w[2] * rx - w[0] * rz)
    vr2 = vi[2] - (body_vel[s, 2] + w[0] * ry - w[1] * rx)
    vn = vr0 * nrm[0] + vr1 * nrm[1] + vr2 * nrm[2]
    fn = fn_el
    c = 0.0
    if zeta > 0.0 and mi > 0.0 and k_eff > 0.0:
        c = 2.0 * zeta * math.sqrt(k_eff * mi)
        fn -= c * vn
    if fn < 0.0:
        fn = 0.0
    vt0 = vr0 - vn * nrm[0]; vt1 = vr1 - vn * nrm[1]; vt2 = vr2 - vn * nrm[2]
    vt = math.sqrt(vt0 * vt0 + vt1 * vt1 + vt2 * vt2)
    mu = muk + (mus - muk) * math.exp(-beta * vt)
    if vreg <= 0.0:
        r = body_rot[s]
        # stored force (segment axes) -> world, onto the tangent plane, magnitude kept
        g0 = r[0, 0] * ft_store[0] + r[0, 1] * ft_store[1] + r[0, 2] * ft_store[2]
        g1 = r[1, 0] * ft_store[0] + r[1, 1] * ft_store[1] + r[1, 2] * ft_store[2]
        g2 = r[2, 0] * ft_store[0] + r[2, 1] * ft_store[1] + r[2, 2] * ft_store[2]
        old = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
        gn = g0 * nrm[0] + g1 * nrm[1] + g2 * nrm[2]
        g0 -= gn * nrm[0]; g1 -= gn * nrm[1]; g2 -= gn * nrm[2]
        new = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
        if new > 0.0:
            sc = old / new
            g0 *= sc; g1 *= sc; g2 *= sc
        # elastic trial, then the damped total against the friction limit
        g0 -= k_eff * dt * vt0; g1 -= k_eff * dt * vt1; g2 -= k_eff * dt * vt2
        t0 = g0 - c * vt0; t1 = g1 - c * vt1; t2 = g2 - c * vt2
        tm = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        lim = mu * fn
        if tm > lim:                      # slip: on the limit, the store with it
            sc = lim / tm
            t0 *= sc; t1 *= sc; t2 *= sc
            g0, g1, g2 = t0, t1, t2
        if commit:
            for i in range(3):
                ft_store[i] = r[0, i] * g0 + r[1, i] * g1 + r[2, i] * g2
        f[0] = fn * nrm[0] + t0
        f[1] = fn * nrm[1] + t1
        f[2] = fn * nrm[2] + t2
        return fn
    if mi > 0.0 and mu * fn * dt > vreg * mi:
        vreg = mu * fn * dt / mi
    if vt >= vreg:
        inv = 1.0 / vt if vt > 0.0 else 0.0
    else:
        inv = (2.0 - vt / vreg) / vreg
    ft = mu * fn * inv
    f[0] = fn * nrm[0] - ft * vt0
    f[1] = fn * nrm[1] - ft * vt1
    f[2] = fn * nrm[2] - ft * vt2
    return fn


@njit(cache=True, nogil=True)
def fe_contact_forces(t, dt, commit, x, v, node_mass, slave_ptr, slave_node, pair_ptr, pair_seg,
                      tstart, tend, mu_s, mu_k, beta, pen_dist, law, k_pen, zeta, vreg,
                      funcs, signs, func_d, part_kind, part_adr, part_num, data,
                      ell_semi, ell_center, ell_rot, ell_power,
                      body_pos, body_rot, body_vel, body_omega,
                      active, pair_dmax, pair_wmax, delta_buf, ft_ptr, ft_store, ft_dirty,
                      f_slave, pen, f_seg, m_seg, f_contact, fn_contact):
    """Contact forces of every CONTACT at time t for a step dt [s] (the
    friction regularisation's stability, `_node_force`; see the module doc).

    Slave entry j of contact c: ``slave_ptr[c] <= j < slave_ptr[c+1]``,
    node ``slave_node[j]``, ``active[j]`` (cleared by the penetration check
    when ``commit``).  Pair p (``pair_ptr[c] <= p < pair_ptr[c+1]``) is
    contact c against segment ``pair_seg[p]`` with ATB history
    ``pair_dmax``/``pair_wmax``; its stick-slip friction store of slave
    entry j is ``ft_store[ft_ptr[p] + j - slave_ptr[c]]`` (3,) N in the
    segment's axes (`_node_force`; cleared when the node is not in
    contact); ``ft_dirty[p]`` 1 while pair p's stores may be nonzero (a pair
    out of contact clears them once, not every cycle: the seat's 7632
    stores).  Outputs (zeroed here): f_slave (n_entry,
    3) N on the nodes; pen (n_entry,) m the largest penetration; f_seg,
    m_seg (n_seg, 3) on the segments (moment about the CG); f_contact
    (n_contact, 3) the sum on the FE nodes; fn_contact (n_contact,) the
    sum of normal magnitudes.  ``delta_buf`` (n_entry,) scratch.  Returns
    the number of (node, segment) contacts."""
    f_slave[:] = 0.0
    pen[:] = 0.0
    f_seg[:] = 0.0
    m_seg[:] = 0.0
    f_contact[:] = 0.0
    fn_contact[:] = 0.0
    cw = np.empty(3)
    qw = np.empty((3, 3))
    half = np.empty(3)
    nrm = np.empty(3)
    f = np.empty(3)
    count = 0
    for c in range(len(slave_ptr) - 1):
        if t < tstart[c] or t > tend[c]:
            continue
        j0, j1 = slave_ptr[c], slave_ptr[c + 1]
        # the slave set's box: a segment whose box misses it is skipped whole
        lo0 = lo1 = lo2 = 1e300
        hi0 = hi1 = hi2 = -1e300
        for j in range(j0, j1):
            i = slave_node[j]
            lo0 = min(lo0, x[i, 0]); hi0 = max(hi0, x[i, 0])
            lo1 = min(lo1, x[i, 1]); hi1 = max(hi1, x[i, 1])
            lo2 = min(lo2, x[i, 2]); hi2 = max(hi2, x[i, 2])
        for pr in range(pair_ptr[c], pair_ptr[c + 1]):
            s = pair_seg[pr]
            _frame(s, s, body_pos, body_rot, ell_center, ell_rot, cw, qw)
            semi = ell_semi[s]
            pw = ell_power[s]
            _box(qw, semi, pw, half)
            dmax_now = 0.0
            dsum = 0.0
            miss = (cw[0] + half[0] < lo0 or cw[0] - half[0] > hi0 or cw[1] + half[1] < lo1
                    or cw[1] - half[1] > hi1 or cw[2] + half[2] < lo2 or cw[2] - half[2] > hi2)
            for j in range(j0, j0 if miss else j1):     # a missed box: no node, no loop
                delta_buf[j] = -1.0
                if active[j] == 0:
                    continue
                i = slave_node[j]
                if abs(x[i, 0] - cw[0]) > half[0] or abs(x[i, 1] - cw[1]) > half[1] \
                        or abs(x[i, 2] - cw[2]) > half[2]:
                    continue
                d = _penetration(x[i], cw, qw, semi, pw, half, nrm)
                if d <= 0.0:
                    continue
                if pen_dist[c] > 0.0 and d > pen_dist[c]:
                    if commit:
                        active[j] = 0
                    continue
                delta_buf[j] = d
                dsum += d
                if d > dmax_now:
                    dmax_now = d
            if dsum <= 0.0:
                if commit:
                    pair_dmax[pr] = 0.0
                    pair_wmax[pr] = 0.0
                    if ft_dirty[pr]:
                        ft_store[ft_ptr[pr]:ft_ptr[pr] + j1 - j0] = 0.0
                        ft_dirty[pr] = 0
                continue
            if commit:
                ft_dirty[pr] = 1
            if law[c] == LAW_ATB:
                ftot = contact_normal_force(dmax_now, 0.0, pair_dmax[pr], pair_wmax[pr],
                                            funcs[c], signs[c], func_d, part_kind, part_adr,
                                            part_num, data)
                k_eff = ftot / dsum
                if commit and dmax_now > pair_dmax[pr]:
                    pair_wmax[pr] += virgin_work(pair_dmax[pr], dmax_now, funcs[c, 0], func_d,
                                                 part_kind, part_adr, part_num, data)
                    pair_dmax[pr] = dmax_now
            else:
                k_eff = k_pen[c]
            for j in range(j0, j1):
                d = delta_buf[j]
                if d <= 0.0:
                    if commit:       # out of contact: the stick spring is unloaded
                        kf = ft_ptr[pr] + j - j0
                        ft_store[kf, 0] = 0.0
                        ft_store[kf, 1] = 0.0
                        ft_store[kf, 2] = 0.0
                    continue
                i = slave_node[j]
                _penetration(x[i], cw, qw, semi, pw, half, nrm)
                fn = _node_force(x[i], v[i], node_mass[i], d, nrm, k_eff * d, k_eff, zeta[c],
                                 mu_s[c], mu_k[c], beta[c], vreg[c], dt, s, body_pos, body_rot,
                                 body_vel, body_omega, ft_store[ft_ptr[pr] + j - j0], commit, f)
                count += 1
                if d > pen[j]:
                    pen[j] = d
                rx = x[i, 0] - body_pos[s, 0]
                ry = x[i, 1] - body_pos[s, 1]
                rz = x[i, 2] - body_pos[s, 2]
                for k in range(3):
                    f_slave[j, k] += f[k]
                    f_seg[s, k] -= f[k]
                    f_contact[c, k] += f[k]
                m_seg[s, 0] -= ry * f[2] - rz * f[1]
                m_seg[s, 1] -= rz * f[0] - rx * f[2]
                m_seg[s, 2] -= rx * f[1] - ry * f[0]
                fn_contact[c] += fn
    return count


@njit(**JIT)
def contact_work(dt_prev, has_prev, f_slave, slave_node, v_half, f_seg, m_seg, seg_vel,
                 seg_omega, f_prev, fs_prev, ms_prev):
    """(work on the FE nodes, work on the segments) [J] of the contact forces
    over the last step (`FEContact.account_work`: trapezoidal, 1/2 dt_prev
    (f^{n-1} + f^n) . v, the previous forces ``f_prev``, ``fs_prev``,
    ``ms_prev``; zero without ``has_prev``), then those = the forces now.
    One loop, no temporaries (it runs every FE cycle)."""
    wn = 0.0
    wo = 0.0
    if has_prev and dt_prev > 0.0:
        for j in range(slave_node.shape[0]):
            i = slave_node[j]
            for d in range(3):
                wn += (f_prev[j, d] + f_slave[j, d]) * v_half[i, d]
        ws = 0.0
        wm = 0.0
        for s in range(f_seg.shape[0]):
            for d in range(3):
                ws += (fs_prev[s, d] + f_seg[s, d]) * seg_vel[s, d]
                wm += (ms_prev[s, d] + m_seg[s, d]) * seg_omega[s, d]
        wn = 0.5 * dt_prev * wn
        wo = 0.5 * dt_prev * (ws + wm)
    f_prev[:, :] = f_slave
    fs_prev[:, :] = f_seg
    ms_prev[:, :] = m_seg
    return wn, wo


# ---------------------------------------------------------------------------
def _segment_index(name, seg_names, where):
    t = name.strip().upper()
    names = [n.strip().upper() for n in seg_names]
    if t.isdigit():
        k = int(t)
        if not 1 <= k <= len(names):
            raise InputError(f"{where}: ATBSURF names segment {k}; the occupant has segments "
                             f"1..{len(names)}")
        return k - 1
    if t in names:
        if names.count(t) > 1:
            raise InputError(f"{where}: ATBSURF segment name {name!r} is not unique in the "
                             "occupant file; give its number")
        return names.index(t)
    raise InputError(f"{where}: ATBSURF names segment {name!r}, which the occupant file does "
                     f"not have (segments: {', '.join(names)})")


def _si_functions(om, numbers, where):
    """Copies of the occupant's E-function arrays with the rows of
    ``numbers`` (F, R, G of each contact) in SI, and their indices (n, 5)."""
    func_d = om.func_d.copy()
    kind, adr, num = om.func_part_kind.copy(), om.func_part_adr.copy(), om.func_part_num.copy()
    data = om.func_data.copy()
    ids = [int(i) for i in om.func_id]
    u = om.units
    # allowed roles and the scale (x, y) of a function still in deck units
    roles = ({0, 1}, (u.length_to_m, u.force_to_n)), ({0, 4}, (u.length_to_m, 1.0)), \
        ({0, 6}, (u.length_to_m, 1.0))
    done = set()
    funcs = np.full((len(numbers), 5), -1, np.int64)
    for c, row in enumerate(numbers):
        for slot, number in enumerate(row):
            if number <= 0:
                continue
            if number not in ids:
                raise InputError(f"{where[c]}: CONTLAW names E-card function {number}, which the "
                                 f"occupant file does not define")
            k = ids.index(number)
            ok, (sx, sy) = roles[slot]
            role = int(om.func_role[k])
            if role not in ok:
                raise InputError(f"{where[c]}: E-card function {number} is used by the occupant "
                                 "file in another role (units); give the contact its own function")
            if role == 0 and k not in done:
                done.add(k)
                if kind[k, 0] == 1:
                    func_d[k, 0] *= sx
                    func_d[k, 2] *= sy
                else:
                    func_d[k, :3] *= sx
                for p in range(2):
                    a, n = adr[k, p], num[k, p]
                    if kind[k, p] == 2:
                        data[a:a + n] *= sy / sx ** np.arange(n)
                    elif kind[k, p] == 3:
                        data[a:a + 2 * n:2] *= sx
                        data[a + 1:a + 2 * n:2] *= sy
            funcs[c, (0, 2, 3)[slot]] = k
    return funcs, func_d, kind, adr, num, data


class FEContact:
    """The deck's CONTACTs against the occupant ``om`` / kernel arrays ``ka``.

    ``node_mass`` (n_node,) kg: the FE lumped masses (damping and the
    stable step).  After `evaluate`: ``f_slave`` (n_entry, 3) N on the
    nodes ``slave_node``; ``f_seg``, ``m_seg`` (n_seg, 3) on the segments
    (N, N m about the CG); ``f_contact`` (n_contact, 3) on the FE per
    contact; ``pen`` (n_entry,) m; ``n_touch``; ``active`` (n_entry,) 0
    once released by the penetration check."""

    def __init__(self, model, om, ka, node_mass):
        n = len(model.contact_id)
        self.n_contact = n
        self.ids = model.contact_id.copy()
        self.where = [f"CONTACT {int(i)} ({w})" for i, w in zip(model.contact_id,
                                                                model.contact_where)]
        self.slave_ptr = model.contact_slave_ptr.astype(np.int64)
        self.slave_node = model.contact_slave_node.astype(np.int64)
        seg_names = tuple(om.seg_name)
        pairs, ptr = [], [0]
        for c in range(n):
            names = model.contact_master[c]
            if len(names) == 1 and names[0] == "ALL":
                segs = list(range(om.n_seg))
            else:
                segs = sorted({_segment_index(nm, seg_names, self.where[c]) for nm in names})
            pairs += segs
            ptr.append(len(pairs))
        self.pair_ptr = np.array(ptr, np.int64)
        self.pair_seg = np.array(pairs, np.int64)
        self.tstart, self.tend = model.contact_tstart.copy(), model.contact_tend.copy()
        self.mu_s, self.mu_k = model.contact_mu_s.copy(), model.contact_mu_k.copy()
        self.beta, self.pen_dist = model.contact_beta.copy(), model.contact_pen_dist.copy()
        self.law, self.k_pen = model.contact_law.copy(), model.contact_k.copy()
        self.zeta = model.contact_zeta.copy()
        # VREG blank: stick-slip friction (0 here); given: the regularised law
        self.vreg = np.where(np.isnan(model.contact_vreg), 0.0, model.contact_vreg)
        numbers = [tuple(int(v) for v in row) if self.law[c] == LAW_ATB else (0, 0, 0)
                   for c, row in enumerate(model.contact_func)]
        if any(any(r) for r in numbers):
            (self.funcs, self.func_d, self.part_kind, self.part_adr, self.part_num,
             self.func_data) = _si_functions(om, numbers, self.where)
        else:
            self.funcs = np.full((n, 5), -1, np.int64)
            self.func_d = np.zeros((1, 5))
            self.part_kind = self.part_adr = self.part_num = np.zeros((1, 2), np.int64)
            self.func_data = np.zeros(1)
        self.signs = np.ones((n, 5))
        self.ell_semi = np.ascontiguousarray(ka.ell_semiaxes[:om.n_seg])
        self.ell_center = np.ascontiguousarray(ka.ell_center[:om.n_seg])
        self.ell_rot = np.ascontiguousarray(ka.ell_rot[:om.n_seg])
        self.ell_power = np.ascontiguousarray(ka.ell_power[:om.n_seg])
        self.node_mass = np.asarray(node_mass, float)
        ne, ns = len(self.slave_node), om.n_seg
        self.active = np.ones(ne, np.uint8)
        self.pair_dmax = np.zeros(len(self.pair_seg))
        self.pair_wmax = np.zeros(len(self.pair_seg))
        self._delta = np.zeros(ne)
        # stick-slip store per (pair, slave entry of its contact), N in segment axes
        npair = np.diff(self.pair_ptr)
        nslave = np.diff(self.slave_ptr)
        self.ft_ptr = np.concatenate([[0], np.cumsum(np.repeat(nslave, npair))]).astype(np.int64)
        self.ft_store = np.zeros((int(self.ft_ptr[-1]), 3))
        self.ft_dirty = np.zeros(len(self.pair_seg), np.uint8)   # 1: a pair's stores may be set
        self.f_slave = np.zeros((ne, 3))
        self.pen = np.zeros(ne)
        self.f_seg = np.zeros((ns, 3))
        self.m_seg = np.zeros((ns, 3))
        self.f_contact = np.zeros((n, 3))
        self.fn_contact = np.zeros(n)
        self.n_touch = 0
        self.work_fe = 0.0       # J, work of the contact forces on the FE nodes
        self.work_occ = 0.0      # J, work of the reactions on the segments
        self._prev = None        # the last forces (f_slave, f_seg, m_seg) once there are some
        self._prev_buf = (np.zeros((ne, 3)), np.zeros((ns, 3)), np.zeros((ns, 3)))
        self.notes = [f"{w}: SIDE BOTH acts as TOP (the occupant's ellipsoids are closed "
                      "surfaces)" for w, s in zip(self.where, model.contact_side) if s == "BOTH"]

    def account_work(self, dt_prev, v_half, seg_vel, seg_omega):
        """Trapezoidal work of the contact forces over the last step
        t^{n-1} -> t^n (call after `evaluate` at t^n): on the nodes
        1/2 (f^{n-1} + f^n) . v^{n-1/2} dt_prev (``v_half`` the FE velocities
        before this cycle's update), on the segments 1/2 (F^{n-1} + F^n) .
        v^n dt_prev (semi-implicit Euler: q^n - q^{n-1} = dt v^n) and the
        moments likewise with omega^n.  Exact for a linear spring (the
        stored energy 1/2 k delta^2), as the FE's own work accounts.
        ``seg_vel``, ``seg_omega``: (>= n_seg, 3), the first n_seg rows used."""
        has = self._prev is not None
        wn, wo = contact_work(float(dt_prev), has, self.f_slave, self.slave_node, v_half,
                              self.f_seg, self.m_seg, seg_vel, seg_omega, *self._prev_buf)
        if has and dt_prev > 0.0:
            self.work_fe += wn
            self.work_occ += wo
        self._prev = self._prev_buf

    @property
    def interface_energy(self):
        """J stored in or dissipated by the contacts: -(work on both sides)."""
        return -(self.work_fe + self.work_occ)

    def evaluate(self, t, dt, x, v, body_pos, body_rot, body_vel, body_omega, commit=True):
        """Forces at time t for the step dt from FE positions x, velocities v
        and the segment poses (see `fe_contact_forces`)."""
        self.n_touch = fe_contact_forces(
            float(t), float(dt), bool(commit), x, v, self.node_mass, self.slave_ptr, self.slave_node,
            self.pair_ptr, self.pair_seg, self.tstart, self.tend, self.mu_s, self.mu_k, self.beta,
            self.pen_dist, self.law, self.k_pen, self.zeta, self.vreg, self.funcs, self.signs,
            self.func_d, self.part_kind, self.part_adr, self.part_num, self.func_data,
            self.ell_semi, self.ell_center, self.ell_rot, self.ell_power, body_pos, body_rot,
            body_vel, body_omega, self.active, self.pair_dmax, self.pair_wmax, self._delta,
            self.ft_ptr, self.ft_store, self.ft_dirty, self.f_slave, self.pen, self.f_seg,
            self.m_seg, self.f_contact, self.fn_contact)
        return self.n_touch

    def add_nodal(self, f_extra):
        """Add the nodal contact forces into ``f_extra`` (n_node, 3)."""
        np.add.at(f_extra, self.slave_node, self.f_slave)

    def stiffness(self):
        """(n_contact,) N/m: the penalty k, or for ATB the largest slope of
        F over [0, PENV] (or the largest semi-axis without a check)."""
        out = self.k_pen.astype(float).copy()
        for c in range(self.n_contact):
            if self.law[c] != LAW_ATB:
                continue
            cap = self.pen_dist[c] if self.pen_dist[c] > 0 else float(self.ell_semi.max())
            d = np.linspace(0.0, cap, 201)
            fv = np.array([eval_func(self.funcs[c, 0], float(di), self.func_d, self.part_kind,
                                     self.part_adr, self.part_num, self.func_data) for di in d])
            out[c] = max(float(np.max(np.diff(fv) / np.diff(d))), 1e-30)
        return out

    def stable_dt(self, seg_mass):
        """Largest step [s] the contacts allow (no safety factor): 2/omega
        (sqrt(1 + zeta^2) - zeta) of a slave node on its penalty spring, and
        2 sqrt(M_seg / sum k) of a master segment with all its contact's
        slaves on it.  Returns (dt, description)."""
        node, nwhat, seg, swhat = self.stable_dt_parts(seg_mass)
        return (node, nwhat) if node <= seg else (seg, swhat)

    def stable_dt_parts(self, seg_mass):
        """(dt_node, what, dt_segment, what): the slave nodes' limit (caps
        the FE step) and the master segments' (caps the occupant's step when
        it is sub-cycled), see `stable_dt`."""
        best, what = math.inf, "none"
        sbest, swhat = math.inf, "none"
        k = self.stiffness()
        for c in range(self.n_contact):
            nodes = self.slave_node[self.slave_ptr[c]:self.slave_ptr[c + 1]]
            m = self.node_mass[nodes]
            m = m[m > 0]
            z = self.zeta[c]
            if len(m):
                dt = 2.0 * math.sqrt(m.min() / k[c]) * (math.sqrt(1 + z * z) - z)
                if dt < best:
                    best, what = dt, f"{self.where[c]} slave node on k = {k[c]:.4g} N/m"
            ktot = k[c] * (1 if self.law[c] == LAW_ATB else len(nodes))
            for s in self.pair_seg[self.pair_ptr[c]:self.pair_ptr[c + 1]]:
                ms = float(seg_mass[s])
                if ms > 0:
                    dt = 2.0 * math.sqrt(ms / ktot)
                    if dt < sbest:
                        sbest, swhat = dt, f"{self.where[c]} segment {int(s) + 1}"
        return best, what, sbest, swhat
