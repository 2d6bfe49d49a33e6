"""Compiled (numba) kernels of the explicit solver.

Every kernel loops over one entity type with scalar code (no temporaries)
and accumulates into preallocated nodal arrays; each has a plain-NumPy twin
in ``tests/explicit_twins.py`` that the tests compare it against.

Conventions: ``x`` (n_node, 3) current positions [m]; ``rot`` (n_node, 3, 3)
nodal rotation matrices mapping initial (material) vectors to current ones;
``f_int`` / ``m_int`` (n_node, 3) internal resisting forces [N] / moments
[N m] (the gradient of the strain energy: acceleration uses f_ext - f_int);
velocities ``v`` [m/s] and angular velocities ``w`` [rad/s] are global
(spatial) and live at half steps.
"""
import math

import numpy as np
from numba import njit

JIT = dict(cache=True, nogil=True, error_model="numpy")  # inf/nan, not exceptions: the NaN check reports them
# the per-cycle element and nodal loops: fused multiply-add and x/y as x*(1/y)
# allowed (rounding-level changes, 10-25 % faster), never the flags that
# assume finite values (the NaN check relies on inf/NaN propagating)
JIT_HOT = dict(JIT, fastmath={"contract", "arcp"})


# ----------------------------------------------------------------- rotations
@njit(**JIT)
def rot_log(r):
    """Rotation vector (axis * angle) of a 3x3 rotation matrix ``r``."""
    ax = 0.5 * (r[2, 1] - r[1, 2])
    ay = 0.5 * (r[0, 2] - r[2, 0])
    az = 0.5 * (r[1, 0] - r[0, 1])
    s = math.sqrt(ax * ax + ay * ay + az * az)
    c = 0.5 * (r[0, 0] + r[1, 1] + r[2, 2] - 1.0)
    ang = math.atan2(s, c)
    if s < 1e-12:
        return ax, ay, az
    f = ang / s
    return ax * f, ay * f, az * f


@njit(**JIT)
def rot_update(r, px, py, pz):
    """r <- exp([p]x) r in place (Rodrigues), p = rotation increment [rad].
    A step's increment is small (omega dt ~ 1e-4 rad): below 5e-3 rad the
    Taylor series of sin(th)/th and (1 - cos th)/th² to th⁴ (truncation
    < 3e-18, below rounding) replace sqrt, sin and cos (a nodal update
    late in a sled run took ~35 ns per rotating node with them)."""
    th2 = px * px + py * py + pz * pz
    if th2 == 0.0:
        return
    if th2 < 2.5e-5:
        s = 1.0 - th2 / 6.0 * (1.0 - th2 / 20.0)
        c1 = 0.5 - th2 / 24.0 * (1.0 - th2 / 30.0)
    else:
        th = math.sqrt(th2)
        s = math.sin(th) / th
        c1 = (1.0 - math.cos(th)) / th2
    # E = I + s [p]x + c1 [p]x^2
    e00 = 1.0 - c1 * (py * py + pz * pz)
    e11 = 1.0 - c1 * (px * px + pz * pz)
    e22 = 1.0 - c1 * (px * px + py * py)
    e01 = -s * pz + c1 * px * py
    e10 = s * pz + c1 * px * py
    e02 = s * py + c1 * px * pz
    e20 = -s * py + c1 * px * pz
    e12 = -s * px + c1 * py * pz
    e21 = s * px + c1 * py * pz
    for k in range(3):
        a0 = r[0, k]
        a1 = r[1, k]
        a2 = r[2, k]
        r[0, k] = e00 * a0 + e01 * a1 + e02 * a2
        r[1, k] = e10 * a0 + e11 * a1 + e12 * a2
        r[2, k] = e20 * a0 + e21 * a1 + e22 * a2


# ----------------------------------------------------------------- tables
@njit(**JIT)
def table_eval(ptr, tx, ty, extrap, k, xv):
    """Piecewise-linear table ``k`` (CSR ``ptr`` into ``tx``, ``ty``) at ``xv``;
    extrap[k] 0: linear extrapolation from the end segments (Nastran
    TABLED1), else the end values are held."""
    a = ptr[k]
    b = ptr[k + 1]
    n = b - a
    if n == 1:
        return ty[a]
    if xv <= tx[a]:
        if extrap[k] != 0 or tx[a + 1] == tx[a]:
            return ty[a]
        return ty[a] + (ty[a + 1] - ty[a]) * (xv - tx[a]) / (tx[a + 1] - tx[a])
    if xv >= tx[b - 1]:
        if extrap[k] != 0 or tx[b - 1] == tx[b - 2]:
            return ty[b - 1]
        return ty[b - 2] + (ty[b - 1] - ty[b - 2]) * (xv - tx[b - 2]) / (tx[b - 1] - tx[b - 2])
    lo = a
    hi = b - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if tx[mid] <= xv:
            lo = mid
        else:
            hi = mid
    dx = tx[hi] - tx[lo]
    if dx <= 0.0:
        return 0.5 * (ty[lo] + ty[hi])
    return ty[lo] + (ty[hi] - ty[lo]) * (xv - tx[lo]) / dx


@njit(**JIT)
def table_inverse(ptr, tx, ty, k, yv):
    """Smallest x with table k (non-decreasing y) equal to ``yv`` (clamped)."""
    a = ptr[k]
    b = ptr[k + 1]
    if yv <= ty[a]:
        return tx[a]
    for i in range(a + 1, b):
        if ty[i] >= yv:
            dy = ty[i] - ty[i - 1]
            if dy <= 0.0:
                return tx[i - 1]
            return tx[i - 1] + (tx[i] - tx[i - 1]) * (yv - ty[i - 1]) / dy
    return tx[b - 1]


# ----------------------------------------------------------------- loads
@njit(**JIT)
def apply_loads(t, load_node, load_comp, load_val, load_table, load_delay,
                ptr, tx, ty, extrap, f_ext, m_ext):
    """f_ext/m_ext (n_node, 3) += sum_k val_k * table_k(t - delay_k) along
    basic component load_comp[k] (0-2 force, 3-5 moment).  Table -1 = constant."""
    for k in range(load_node.shape[0]):
        tk = t - load_delay[k]
        if load_table[k] >= 0:
            if tk < 0.0:
                continue
            s = table_eval(ptr, tx, ty, extrap, load_table[k], tk)
        else:
            s = 1.0
        c = load_comp[k]
        if c < 3:
            f_ext[load_node[k], c] += s * load_val[k]
        else:
            m_ext[load_node[k], c - 3] += s * load_val[k]


# ----------------------------------------------------------------- beams
@njit(**JIT_HOT)
def beam_forces(x, rot, conn, off, e0, l0, ka, kt, kz, ky, f_int, m_int, res):
    """Corotational 2-node beam (Crisfield, Non-linear FE
    Analysis of Solids and Structures vol. 2, 1997, ch. 17, simplified
    frame without the consistent rotational terms).

    The local resultants are linear in the local deformations (elongation
    u = l - L0, twist, the four end rotations relative to the chord), with
    the coefficients of the element's local stiffness matrix after
    transverse shear (Timoshenko, K1/K2) and static condensation of pin
    flags (`bajadyn.explicit.prepare.beam_section_stiffness`):
    N = ka u, T = kt (th_bx - th_ax), per bending plane
    M_a = k[0] th_a + k[1] th_b, M_b = k[1] th_a + k[2] th_b
    (Euler-Bernoulli, no pins: k = EI/L0 (4, 2, 4)); shears from
    equilibrium on the current chord, V_y = (Mz_a + Mz_b)/l,
    V_z = -(My_a + My_b)/l.

    off (n_beam, 2, 3) end offsets (material, basic at t=0) [m];
    e0 (n_beam, 3, 3) rows: initial element x, y, z; l0 initial length [m];
    ka [N/m], kt [N m]; kz (n_beam, 3) plane 1 (x-y, I1/K1, moments about
    z) and ky (n_beam, 3) plane 2 (x-z, I2/K2, moments about y) [N m].
    res (n_beam, 8) out: N, Vy, Vz, T, My_a, Mz_a, My_b, Mz_b (local, N
    and N m).
    """
    for e in range(conn.shape[0]):
        a = conn[e, 0]
        b = conn[e, 1]
        # current offset vectors R_i off_i and end points
        oax = rot[a, 0, 0] * off[e, 0, 0] + rot[a, 0, 1] * off[e, 0, 1] + rot[a, 0, 2] * off[e, 0, 2]
        oay = rot[a, 1, 0] * off[e, 0, 0] + rot[a, 1, 1] * off[e, 0, 1] + rot[a, 1, 2] * off[e, 0, 2]
        oaz = rot[a, 2, 0] * off[e, 0, 0] + rot[a, 2, 1] * off[e, 0, 1] + rot[a, 2, 2] * off[e, 0, 2]
        obx = rot[b, 0, 0] * off[e, 1, 0] + rot[b, 0, 1] * off[e, 1, 1] + rot[b, 0, 2] * off[e, 1, 2]
        oby = rot[b, 1, 0] * off[e, 1, 0] + rot[b, 1, 1] * off[e, 1, 1] + rot[b, 1, 2] * off[e, 1, 2]
        obz = rot[b, 2, 0] * off[e, 1, 0] + rot[b, 2, 1] * off[e, 1, 1] + rot[b, 2, 2] * off[e, 1, 2]
        dx = x[b, 0] + obx - x[a, 0] - oax
        dy = x[b, 1] + oby - x[a, 1] - oay
        dz = x[b, 2] + obz - x[a, 2] - oaz
        ln = math.sqrt(dx * dx + dy * dy + dz * dz)
        e1x = dx / ln
        e1y = dy / ln
        e1z = dz / ln
        # q = mean of the nodal images of the initial y axis
        qx = 0.0
        qy = 0.0
        qz = 0.0
        for j in range(3):
            qx += (rot[a, 0, j] + rot[b, 0, j]) * e0[e, 1, j]
            qy += (rot[a, 1, j] + rot[b, 1, j]) * e0[e, 1, j]
            qz += (rot[a, 2, j] + rot[b, 2, j]) * e0[e, 1, j]
        e3x = e1y * qz - e1z * qy
        e3y = e1z * qx - e1x * qz
        e3z = e1x * qy - e1y * qx
        n3 = math.sqrt(e3x * e3x + e3y * e3y + e3z * e3z)
        e3x /= n3
        e3y /= n3
        e3z /= n3
        e2x = e3y * e1z - e3z * e1y
        e2y = e3z * e1x - e3x * e1z
        e2z = e3x * e1y - e3y * e1x
        # deformational rotations, rotation vectors of Rbar_i = E R_i E0^T:
        # Rbar_i[j,k] = e_j . g_k, g_k = R_i e0_k (written out here, not in a
        # helper: a call per end passed and reference-counted the arrays)
        t_ax = t_ay = t_az = t_bx = t_by = t_bz = 0.0
        for side in range(2):
            i = a if side == 0 else b
            gx = rot[i, 0, 0] * e0[e, 0, 0] + rot[i, 0, 1] * e0[e, 0, 1] + rot[i, 0, 2] * e0[e, 0, 2]
            gy = rot[i, 1, 0] * e0[e, 0, 0] + rot[i, 1, 1] * e0[e, 0, 1] + rot[i, 1, 2] * e0[e, 0, 2]
            gz = rot[i, 2, 0] * e0[e, 0, 0] + rot[i, 2, 1] * e0[e, 0, 1] + rot[i, 2, 2] * e0[e, 0, 2]
            r00 = e1x * gx + e1y * gy + e1z * gz
            r10 = e2x * gx + e2y * gy + e2z * gz
            r20 = e3x * gx + e3y * gy + e3z * gz
            gx = rot[i, 0, 0] * e0[e, 1, 0] + rot[i, 0, 1] * e0[e, 1, 1] + rot[i, 0, 2] * e0[e, 1, 2]
            gy = rot[i, 1, 0] * e0[e, 1, 0] + rot[i, 1, 1] * e0[e, 1, 1] + rot[i, 1, 2] * e0[e, 1, 2]
            gz = rot[i, 2, 0] * e0[e, 1, 0] + rot[i, 2, 1] * e0[e, 1, 1] + rot[i, 2, 2] * e0[e, 1, 2]
            r01 = e1x * gx + e1y * gy + e1z * gz
            r11 = e2x * gx + e2y * gy + e2z * gz
            r21 = e3x * gx + e3y * gy + e3z * gz
            gx = rot[i, 0, 0] * e0[e, 2, 0] + rot[i, 0, 1] * e0[e, 2, 1] + rot[i, 0, 2] * e0[e, 2, 2]
            gy = rot[i, 1, 0] * e0[e, 2, 0] + rot[i, 1, 1] * e0[e, 2, 1] + rot[i, 1, 2] * e0[e, 2, 2]
            gz = rot[i, 2, 0] * e0[e, 2, 0] + rot[i, 2, 1] * e0[e, 2, 1] + rot[i, 2, 2] * e0[e, 2, 2]
            r02 = e1x * gx + e1y * gy + e1z * gz
            r12 = e2x * gx + e2y * gy + e2z * gz
            r22 = e3x * gx + e3y * gy + e3z * gz
            px = 0.5 * (r21 - r12)
            py = 0.5 * (r02 - r20)
            pz = 0.5 * (r10 - r01)
            s2 = px * px + py * py + pz * pz
            if s2 < 1e-4 and r00 + r11 + r22 > 1.0:
                # asin(s)/s series (error < 1e-13 for s < 0.01): no sqrt/atan2 for small angles
                f = 1.0 + s2 * (1.0 / 6.0 + s2 * (3.0 / 40.0))
            else:
                sn = math.sqrt(s2)
                f = math.atan2(sn, 0.5 * (r00 + r11 + r22 - 1.0)) / sn
            if side == 0:
                t_ax, t_ay, t_az = px * f, py * f, pz * f
            else:
                t_bx, t_by, t_bz = px * f, py * f, pz * f
        L = l0[e]
        nf = ka[e] * (ln - L)
        tq = kt[e] * (t_bx - t_ax)
        mza = kz[e, 0] * t_az + kz[e, 1] * t_bz
        mzb = kz[e, 1] * t_az + kz[e, 2] * t_bz
        mya = ky[e, 0] * t_ay + ky[e, 1] * t_by
        myb = ky[e, 1] * t_ay + ky[e, 2] * t_by
        vy = (mza + mzb) / ln
        vz = -(mya + myb) / ln
        # global force on end b (node a gets the negative)
        fbx = nf * e1x - vy * e2x - vz * e3x
        fby = nf * e1y - vy * e2y - vz * e3y
        fbz = nf * e1z - vy * e2z - vz * e3z
        f_int[a, 0] -= fbx
        f_int[a, 1] -= fby
        f_int[a, 2] -= fbz
        f_int[b, 0] += fbx
        f_int[b, 1] += fby
        f_int[b, 2] += fbz
        # moments (local a: -T, Mya, Mza; b: T, Myb, Mzb) + offset lever arms
        max_ = -tq * e1x + mya * e2x + mza * e3x
        may_ = -tq * e1y + mya * e2y + mza * e3y
        maz_ = -tq * e1z + mya * e2z + mza * e3z
        mbx_ = tq * e1x + myb * e2x + mzb * e3x
        mby_ = tq * e1y + myb * e2y + mzb * e3y
        mbz_ = tq * e1z + myb * e2z + mzb * e3z
        # r x f with f_a = -f_b
        m_int[a, 0] += max_ - (oay * fbz - oaz * fby)
        m_int[a, 1] += may_ - (oaz * fbx - oax * fbz)
        m_int[a, 2] += maz_ - (oax * fby - oay * fbx)
        m_int[b, 0] += mbx_ + (oby * fbz - obz * fby)
        m_int[b, 1] += mby_ + (obz * fbx - obx * fbz)
        m_int[b, 2] += mbz_ + (obx * fby - oby * fbx)
        res[e, 0] = nf
        res[e, 1] = vy
        res[e, 2] = vz
        res[e, 3] = tq
        res[e, 4] = mya
        res[e, 5] = mza
        res[e, 6] = myb
        res[e, 7] = mzb


# ----------------------------------------------------------------- rods and belts
@njit(**JIT)
def rod_forces(x, conn, l0, ea, f_int, res):
    """Linear elastic 2-node rod (CROD): N = EA (l - L0) / L0 [N] along the chord."""
    for e in range(conn.shape[0]):
        a = conn[e, 0]
        b = conn[e, 1]
        dx = x[b, 0] - x[a, 0]
        dy = x[b, 1] - x[a, 1]
        dz = x[b, 2] - x[a, 2]
        ln = math.sqrt(dx * dx + dy * dy + dz * dz)
        nf = ea[e] * (ln - l0[e]) / l0[e]
        s = nf / ln
        f_int[a, 0] -= s * dx
        f_int[a, 1] -= s * dy
        f_int[a, 2] -= s * dz
        f_int[b, 0] += s * dx
        f_int[b, 1] += s * dy
        f_int[b, 2] += s * dz
        res[e] = nf


@njit(**JIT)
def belt_forces(x, v, conn, lu, lmin, load_tab, unload_tab, damp_c, ptr, tx, ty, extrap,
                eps_max, shift, f_int, res, res_damp):
    """Tension-only 1D belt (LS-DYNA Keyword User's Manual, *MAT_SEATBELT behaviour).

    lu (n_belt,) unstretched length [m] (slack and pretension included);
    strain eps = (l - lu) / max(lu, lmin); loading F_L(eps) = table
    load_tab; below the historical maximum eps_max the element follows the
    unloading table shifted along the strain axis so that it passes through
    (eps_max, F_L(eps_max)) (unload_tab < 0 or equal: elastic on F_L);
    F = max(F, 0) (no compression); damping damp_c [N s] * d(eps)/dt while
    in tension.  State eps_max, shift (n_belt,) updated in place (shift NaN
    = to be computed).  res (n_belt,) tension [N], res_damp (n_belt,) its
    damping part [N] (for the energy bookkeeping).  Returns the damping
    power [W] at the velocities ``v`` (dissipated, >= 0)."""
    p_damp = 0.0
    for e in range(conn.shape[0]):
        a = conn[e, 0]
        b = conn[e, 1]
        dx = x[b, 0] - x[a, 0]
        dy = x[b, 1] - x[a, 1]
        dz = x[b, 2] - x[a, 2]
        ln = math.sqrt(dx * dx + dy * dy + dz * dz)
        le = lu[e] if lu[e] > lmin[e] else lmin[e]
        eps = (ln - lu[e]) / le
        res_damp[e] = 0.0
        if eps <= 0.0:
            res[e] = 0.0
            continue
        lt = load_tab[e]
        ut = unload_tab[e]
        if eps >= eps_max[e] or ut < 0:
            fl = table_eval(ptr, tx, ty, extrap, lt, eps)
            if eps > eps_max[e]:
                eps_max[e] = eps
                shift[e] = np.nan
            f = fl
        else:
            if shift[e] != shift[e]:
                fmax = table_eval(ptr, tx, ty, extrap, lt, eps_max[e])
                shift[e] = eps_max[e] - table_inverse(ptr, tx, ty, ut, fmax)
            f = table_eval(ptr, tx, ty, extrap, ut, eps - shift[e])
            fl = table_eval(ptr, tx, ty, extrap, lt, eps)
            if f > fl:
                f = fl
        if f < 0.0:
            f = 0.0
        if damp_c[e] > 0.0:
            ldot = (dx * (v[b, 0] - v[a, 0]) + dy * (v[b, 1] - v[a, 1]) + dz * (v[b, 2] - v[a, 2])) / ln
            fd = damp_c[e] * ldot / le
            if f + fd < 0.0:
                fd = -f
            f += fd
            res_damp[e] = fd
            p_damp += fd * ldot
        s = f / ln
        f_int[a, 0] -= s * dx
        f_int[a, 1] -= s * dy
        f_int[a, 2] -= s * dz
        f_int[b, 0] += s * dx
        f_int[b, 1] += s * dy
        f_int[b, 2] += s * dz
        res[e] = f
    return p_damp


# ----------------------------------------------------------------- scalar springs
@njit(**JIT)
def spring_forces(x, x0, rot, frame, dof, k, f_int, m_int, res):
    """CELAS springs between two dofs (dof -1 = ground): force k (u1 - u2)
    along the dof directions (rows of ``frame`` (n_node, 3, 3), the node's
    displacement frame).  Rotational dofs use the rotation vector of the
    nodal rotation (exact for rotations about one axis).  res [N or N m]."""
    for s in range(dof.shape[0]):
        u1 = 0.0
        u2 = 0.0
        for side in range(2):
            d = dof[s, side]
            if d < 0:
                continue
            i = d // 6
            c = d % 6
            if c < 3:
                u = ((x[i, 0] - x0[i, 0]) * frame[i, c, 0] + (x[i, 1] - x0[i, 1]) * frame[i, c, 1]
                     + (x[i, 2] - x0[i, 2]) * frame[i, c, 2])
            else:
                px, py, pz = rot_log(rot[i])
                u = px * frame[i, c - 3, 0] + py * frame[i, c - 3, 1] + pz * frame[i, c - 3, 2]
            if side == 0:
                u1 = u
            else:
                u2 = u
        fs = k[s] * (u1 - u2)
        res[s] = fs
        for side in range(2):
            d = dof[s, side]
            if d < 0:
                continue
            i = d // 6
            c = d % 6
            sg = fs if side == 0 else -fs
            if c < 3:
                for j in range(3):
                    f_int[i, j] += sg * frame[i, c, j]
            else:
                for j in range(3):
                    m_int[i, j] += sg * frame[i, c - 3, j]


# ----------------------------------------------------------------- nodal update
@njit(**JIT)
def _project_fix(mask, frame, i, base, vx, vy, vz):
    """Remove the velocity components of the set bits (base..base+2) of mask."""
    for c in range(3):
        if mask & (1 << (base + c)):
            ex = frame[i, c, 0]
            ey = frame[i, c, 1]
            ez = frame[i, c, 2]
            dot = vx * ex + vy * ey + vz * ez
            vx -= dot * ex
            vy -= dot * ey
            vz -= dot * ez
    return vx, vy, vz


@njit(**JIT_HOT)
def velocity_update(dt_old, dt_new, mass, jrot, tfree, rfree, fix, frame, v, w,
                    f_ext, m_ext, f_int, m_int, grav, alpha, en):
    """Leapfrog velocity update of free nodes (central difference, Belytschko et al. 2014):
    v^{n+1/2} = v^{n-1/2} + dt_avg ((f_ext - f_int - alpha m v^{n-1/2})/m + g),
    omega likewise with the isotropic rotary inertia ``jrot`` (no gyroscopic
    term for a scalar inertia); SPC bits of ``fix`` (bit c = dof c of the
    node frame ``frame`` rows) remove velocity components.

    tfree / rfree (n_node,) uint8: translations / rotations integrated here
    (0 for rigid-body members and massless dofs).  Energy scratch ``en``
    (see `solver.EN_*`): en[0] += kinetic energy at t^n (mean of the two
    half-step velocities), en[1..3] += work of f_int, f_ext (+ gravity),
    damping over (dx^{n-1/2} + dx^{n+1/2})/2, en[4..6] += the half of it
    that lies after t^n.  The velocity at t^n is v^{n-1/2} + dt_old/2 a^n
    (= the mean of the half steps at a constant step; v^0 itself on the
    first cycle, dt_old = 0, where the mean would be the velocity at dt/4
    and understate the initial kinetic energy of a strongly damped mode).
    Returns the first node with a non-finite velocity, or -1."""
    dta = 0.5 * (dt_old + dt_new)
    wn = dt_old / (dt_old + dt_new)
    ke = 0.0
    wi = 0.0
    we = 0.0
    wd = 0.0
    pi_ = 0.0
    pe = 0.0
    pd = 0.0
    bad = -1
    for i in range(mass.shape[0]):
        if tfree[i]:
            m = mass[i]
            ox = v[i, 0]
            oy = v[i, 1]
            oz = v[i, 2]
            dfx = -alpha * m * ox
            dfy = -alpha * m * oy
            dfz = -alpha * m * oz
            fex = f_ext[i, 0] + m * grav[0]
            fey = f_ext[i, 1] + m * grav[1]
            fez = f_ext[i, 2] + m * grav[2]
            nx = ox + dta * (fex - f_int[i, 0] + dfx) / m
            ny = oy + dta * (fey - f_int[i, 1] + dfy) / m
            nz = oz + dta * (fez - f_int[i, 2] + dfz) / m
            if fix[i] & 7:
                nx, ny, nz = _project_fix(fix[i], frame, i, 0, nx, ny, nz)
            v[i, 0] = nx
            v[i, 1] = ny
            v[i, 2] = nz
            ax_ = ox + wn * (nx - ox)
            ay_ = oy + wn * (ny - oy)
            az_ = oz + wn * (nz - oz)
            ke += 0.5 * m * (ax_ * ax_ + ay_ * ay_ + az_ * az_)
            hx = 0.5 * (dt_old * ox + dt_new * nx)
            hy = 0.5 * (dt_old * oy + dt_new * ny)
            hz = 0.5 * (dt_old * oz + dt_new * nz)
            px = 0.5 * dt_new * nx
            py = 0.5 * dt_new * ny
            pz = 0.5 * dt_new * nz
            wi += f_int[i, 0] * hx + f_int[i, 1] * hy + f_int[i, 2] * hz
            we += fex * hx + fey * hy + fez * hz
            wd += dfx * hx + dfy * hy + dfz * hz
            pi_ += f_int[i, 0] * px + f_int[i, 1] * py + f_int[i, 2] * pz
            pe += fex * px + fey * py + fez * pz
            pd += dfx * px + dfy * py + dfz * pz
        if rfree[i]:
            jj = jrot[i]
            ox = w[i, 0]
            oy = w[i, 1]
            oz = w[i, 2]
            dfx = -alpha * jj * ox
            dfy = -alpha * jj * oy
            dfz = -alpha * jj * oz
            nx = ox + dta * (m_ext[i, 0] - m_int[i, 0] + dfx) / jj
            ny = oy + dta * (m_ext[i, 1] - m_int[i, 1] + dfy) / jj
            nz = oz + dta * (m_ext[i, 2] - m_int[i, 2] + dfz) / jj
            if fix[i] & 56:
                nx, ny, nz = _project_fix(fix[i], frame, i, 3, nx, ny, nz)
            w[i, 0] = nx
            w[i, 1] = ny
            w[i, 2] = nz
            ax_ = ox + wn * (nx - ox)
            ay_ = oy + wn * (ny - oy)
            az_ = oz + wn * (nz - oz)
            ke += 0.5 * jj * (ax_ * ax_ + ay_ * ay_ + az_ * az_)
            hx = 0.5 * (dt_old * ox + dt_new * nx)
            hy = 0.5 * (dt_old * oy + dt_new * ny)
            hz = 0.5 * (dt_old * oz + dt_new * nz)
            px = 0.5 * dt_new * nx
            py = 0.5 * dt_new * ny
            pz = 0.5 * dt_new * nz
            wi += m_int[i, 0] * hx + m_int[i, 1] * hy + m_int[i, 2] * hz
            we += m_ext[i, 0] * hx + m_ext[i, 1] * hy + m_ext[i, 2] * hz
            wd += dfx * hx + dfy * hy + dfz * hz
            pi_ += m_int[i, 0] * px + m_int[i, 1] * py + m_int[i, 2] * pz
            pe += m_ext[i, 0] * px + m_ext[i, 1] * py + m_ext[i, 2] * pz
            pd += dfx * px + dfy * py + dfz * pz
    en[0] += ke
    en[1] += wi
    en[2] += we
    en[3] += wd
    en[4] += pi_
    en[5] += pe
    en[6] += pd
    if not math.isfinite(ke):       # a non-finite velocity makes ke non-finite: find it
        bad = _first_nonfinite(tfree, rfree, v, w)
    return bad


@njit(**JIT)
def _first_nonfinite(tfree, rfree, v, w):
    """The first node whose integrated velocity or angular velocity is not
    finite, or -1."""
    for i in range(v.shape[0]):
        for c in range(3):
            if (tfree[i] and not math.isfinite(v[i, c])) or (rfree[i] and not math.isfinite(w[i, c])):
                return i
    return -1


@njit(**JIT_HOT)
def position_update(dt, tfree, rfree, x, v, w, rot):
    """x^{n+1} = x^n + dt v^{n+1/2}; R^{n+1} = exp(dt [omega^{n+1/2}]x) R^n."""
    for i in range(x.shape[0]):
        if tfree[i]:
            x[i, 0] += dt * v[i, 0]
            x[i, 1] += dt * v[i, 1]
            x[i, 2] += dt * v[i, 2]
        if rfree[i]:
            rot_update(rot[i], dt * w[i, 0], dt * w[i, 1], dt * w[i, 2])


# ----------------------------------------------------------------- rigid bodies
@njit(**JIT_HOT)
def rigid_velocity_update(dt_old, dt_new, rb_ptr, rb_node, rb_r0, rb_tie, rb_mass, rb_i0,
                          rb_cons_ptr, rb_cons_r0, rb_cons_dir, rb_cons_kind, rb_x, rb_v, rb_w, rb_rot,
                          v, w, f_ext, m_ext, f_int, m_int, grav, alpha, en):
    """Rigid bodies (RBE2 groups, CONM2 with offset or inertia): gather the
    member forces at the centre of mass, integrate (v_c, omega) with the
    full inertia tensor I = R I0 R^T and the gyroscopic term
    (omega' = I^-1 (M - omega x I omega), omega x I omega at t^n), project onto the body's SPC
    constraints (velocity of a member point along a fixed direction = 0,
    exact mass-metric projection, `_project_rigid`), then set the member
    velocities v_i = v_c + omega x (R r0_i) (and omega_i for members tied in
    rotation).  Energies as in `velocity_update`."""
    dta = 0.5 * (dt_old + dt_new)
    wn = dt_old / (dt_old + dt_new)
    ke = 0.0
    wi = 0.0
    we = 0.0
    wd = 0.0
    pi_ = 0.0
    pe = 0.0
    pd = 0.0
    bad = -1
    ri = np.empty((3, 3))
    ii = np.empty((3, 3))
    inv = np.empty((3, 3))
    ncmax = 0
    for b in range(rb_mass.shape[0]):
        ncmax = max(ncmax, rb_cons_ptr[b + 1] - rb_cons_ptr[b])
    u6 = np.empty(6)
    jr = np.empty((ncmax, 6))
    mj = np.empty((ncmax, 6))
    aa = np.empty((ncmax, ncmax))
    lam = np.empty(ncmax)
    for b in range(rb_mass.shape[0]):
        mb = rb_mass[b]
        fx = mb * grav[0]
        fy = mb * grav[1]
        fz = mb * grav[2]
        mx = 0.0
        my = 0.0
        mz = 0.0
        for k in range(rb_ptr[b], rb_ptr[b + 1]):
            i = rb_node[k]
            rx = rb_rot[b, 0, 0] * rb_r0[k, 0] + rb_rot[b, 0, 1] * rb_r0[k, 1] + rb_rot[b, 0, 2] * rb_r0[k, 2]
            ry = rb_rot[b, 1, 0] * rb_r0[k, 0] + rb_rot[b, 1, 1] * rb_r0[k, 1] + rb_rot[b, 1, 2] * rb_r0[k, 2]
            rz = rb_rot[b, 2, 0] * rb_r0[k, 0] + rb_rot[b, 2, 1] * rb_r0[k, 1] + rb_rot[b, 2, 2] * rb_r0[k, 2]
            gx = f_ext[i, 0] - f_int[i, 0]
            gy = f_ext[i, 1] - f_int[i, 1]
            gz = f_ext[i, 2] - f_int[i, 2]
            fx += gx
            fy += gy
            fz += gz
            mx += ry * gz - rz * gy
            my += rz * gx - rx * gz
            mz += rx * gy - ry * gx
            if rb_tie[k]:
                mx += m_ext[i, 0] - m_int[i, 0]
                my += m_ext[i, 1] - m_int[i, 1]
                mz += m_ext[i, 2] - m_int[i, 2]
        # inertia in the current orientation
        for p in range(3):
            for q in range(3):
                s = 0.0
                for r in range(3):
                    s += rb_rot[b, p, r] * rb_i0[b, r, q]
                ri[p, q] = s
        for p in range(3):
            for q in range(3):
                s = 0.0
                for r in range(3):
                    s += ri[p, r] * rb_rot[b, q, r]
                ii[p, q] = s
        inv3(ii, inv)
        ovx = rb_v[b, 0]
        ovy = rb_v[b, 1]
        ovz = rb_v[b, 2]
        owx = rb_w[b, 0]
        owy = rb_w[b, 1]
        owz = rb_w[b, 2]
        dfx = -alpha * mb * ovx
        dfy = -alpha * mb * ovy
        dfz = -alpha * mb * ovz
        nvx = ovx + dta * (fx + dfx) / mb
        nvy = ovy + dta * (fy + dfy) / mb
        nvz = ovz + dta * (fz + dfz) / mb
        hx = ii[0, 0] * owx + ii[0, 1] * owy + ii[0, 2] * owz
        hy = ii[1, 0] * owx + ii[1, 1] * owy + ii[1, 2] * owz
        hz = ii[2, 0] * owx + ii[2, 1] * owy + ii[2, 2] * owz
        dmx = -alpha * hx
        dmy = -alpha * hy
        dmz = -alpha * hz
        tx_ = mx + dmx - (owy * hz - owz * hy)
        ty_ = my + dmy - (owz * hx - owx * hz)
        tz_ = mz + dmz - (owx * hy - owy * hx)
        # the gyroscopic term at t^n, from omega^n = omega^{n-1/2} + dt_old/2 omega'
        # predicted with the lagged one (at omega^{n-1/2} the torque-free spin is
        # only first-order accurate: the flip phase and the energy drift ~ dt)
        pwx = owx + 0.5 * dt_old * (inv[0, 0] * tx_ + inv[0, 1] * ty_ + inv[0, 2] * tz_)
        pwy = owy + 0.5 * dt_old * (inv[1, 0] * tx_ + inv[1, 1] * ty_ + inv[1, 2] * tz_)
        pwz = owz + 0.5 * dt_old * (inv[2, 0] * tx_ + inv[2, 1] * ty_ + inv[2, 2] * tz_)
        phx = ii[0, 0] * pwx + ii[0, 1] * pwy + ii[0, 2] * pwz
        phy = ii[1, 0] * pwx + ii[1, 1] * pwy + ii[1, 2] * pwz
        phz = ii[2, 0] * pwx + ii[2, 1] * pwy + ii[2, 2] * pwz
        tx_ = mx + dmx - (pwy * phz - pwz * phy)
        ty_ = my + dmy - (pwz * phx - pwx * phz)
        tz_ = mz + dmz - (pwx * phy - pwy * phx)
        nwx = owx + dta * (inv[0, 0] * tx_ + inv[0, 1] * ty_ + inv[0, 2] * tz_)
        nwy = owy + dta * (inv[1, 0] * tx_ + inv[1, 1] * ty_ + inv[1, 2] * tz_)
        nwz = owz + dta * (inv[2, 0] * tx_ + inv[2, 1] * ty_ + inv[2, 2] * tz_)
        # constraints: d . (v_c + omega x r) = 0  <=>  d.v_c + (r x d).omega = 0
        nc = rb_cons_ptr[b + 1] - rb_cons_ptr[b]
        if nc > 0:
            u6[0], u6[1], u6[2], u6[3], u6[4], u6[5] = nvx, nvy, nvz, nwx, nwy, nwz
            _project_rigid(rb_cons_ptr[b], nc, rb_rot[b], rb_cons_r0, rb_cons_dir, rb_cons_kind,
                           mb, inv, u6, jr, mj, aa, lam)
            nvx, nvy, nvz, nwx, nwy, nwz = u6[0], u6[1], u6[2], u6[3], u6[4], u6[5]
        if not (math.isfinite(nvx) and math.isfinite(nvy) and math.isfinite(nvz)
                and math.isfinite(nwx) and math.isfinite(nwy) and math.isfinite(nwz)):
            if bad < 0:
                bad = rb_node[rb_ptr[b]]
        rb_v[b, 0] = nvx
        rb_v[b, 1] = nvy
        rb_v[b, 2] = nvz
        rb_w[b, 0] = nwx
        rb_w[b, 1] = nwy
        rb_w[b, 2] = nwz
        mvx = ovx + wn * (nvx - ovx)          # velocity at t^n, as in velocity_update
        mvy = ovy + wn * (nvy - ovy)
        mvz = ovz + wn * (nvz - ovz)
        mwx = owx + wn * (nwx - owx)
        mwy = owy + wn * (nwy - owy)
        mwz = owz + wn * (nwz - owz)
        ke += 0.5 * mb * (mvx * mvx + mvy * mvy + mvz * mvz)
        ke += 0.5 * (mwx * (ii[0, 0] * mwx + ii[0, 1] * mwy + ii[0, 2] * mwz)
                     + mwy * (ii[1, 0] * mwx + ii[1, 1] * mwy + ii[1, 2] * mwz)
                     + mwz * (ii[2, 0] * mwx + ii[2, 1] * mwy + ii[2, 2] * mwz))
        # gravity and damping work on the body; member forces below
        hcx = 0.5 * (dt_old * ovx + dt_new * nvx)
        hcy = 0.5 * (dt_old * ovy + dt_new * nvy)
        hcz = 0.5 * (dt_old * ovz + dt_new * nvz)
        we += mb * (grav[0] * hcx + grav[1] * hcy + grav[2] * hcz)
        pe += 0.5 * dt_new * mb * (grav[0] * nvx + grav[1] * nvy + grav[2] * nvz)
        wd += dfx * hcx + dfy * hcy + dfz * hcz
        pd += 0.5 * dt_new * (dfx * nvx + dfy * nvy + dfz * nvz)
        hwx = 0.5 * (dt_old * owx + dt_new * nwx)
        hwy = 0.5 * (dt_old * owy + dt_new * nwy)
        hwz = 0.5 * (dt_old * owz + dt_new * nwz)
        wd += dmx * hwx + dmy * hwy + dmz * hwz
        pd += 0.5 * dt_new * (dmx * nwx + dmy * nwy + dmz * nwz)
        for k in range(rb_ptr[b], rb_ptr[b + 1]):
            i = rb_node[k]
            rx = rb_rot[b, 0, 0] * rb_r0[k, 0] + rb_rot[b, 0, 1] * rb_r0[k, 1] + rb_rot[b, 0, 2] * rb_r0[k, 2]
            ry = rb_rot[b, 1, 0] * rb_r0[k, 0] + rb_rot[b, 1, 1] * rb_r0[k, 1] + rb_rot[b, 1, 2] * rb_r0[k, 2]
            rz = rb_rot[b, 2, 0] * rb_r0[k, 0] + rb_rot[b, 2, 1] * rb_r0[k, 1] + rb_rot[b, 2, 2] * rb_r0[k, 2]
            ox = v[i, 0]
            oy = v[i, 1]
            oz = v[i, 2]
            nx = nvx + nwy * rz - nwz * ry
            ny = nvy + nwz * rx - nwx * rz
            nz = nvz + nwx * ry - nwy * rx
            v[i, 0] = nx
            v[i, 1] = ny
            v[i, 2] = nz
            hx = 0.5 * (dt_old * ox + dt_new * nx)
            hy = 0.5 * (dt_old * oy + dt_new * ny)
            hz = 0.5 * (dt_old * oz + dt_new * nz)
            wi += f_int[i, 0] * hx + f_int[i, 1] * hy + f_int[i, 2] * hz
            we += f_ext[i, 0] * hx + f_ext[i, 1] * hy + f_ext[i, 2] * hz
            pi_ += 0.5 * dt_new * (f_int[i, 0] * nx + f_int[i, 1] * ny + f_int[i, 2] * nz)
            pe += 0.5 * dt_new * (f_ext[i, 0] * nx + f_ext[i, 1] * ny + f_ext[i, 2] * nz)
            if rb_tie[k]:
                hx = 0.5 * (dt_old * w[i, 0] + dt_new * nwx)
                hy = 0.5 * (dt_old * w[i, 1] + dt_new * nwy)
                hz = 0.5 * (dt_old * w[i, 2] + dt_new * nwz)
                w[i, 0] = nwx
                w[i, 1] = nwy
                w[i, 2] = nwz
                wi += m_int[i, 0] * hx + m_int[i, 1] * hy + m_int[i, 2] * hz
                we += m_ext[i, 0] * hx + m_ext[i, 1] * hy + m_ext[i, 2] * hz
                pi_ += 0.5 * dt_new * (m_int[i, 0] * nwx + m_int[i, 1] * nwy + m_int[i, 2] * nwz)
                pe += 0.5 * dt_new * (m_ext[i, 0] * nwx + m_ext[i, 1] * nwy + m_ext[i, 2] * nwz)
    en[0] += ke
    en[1] += wi
    en[2] += we
    en[3] += wd
    en[4] += pi_
    en[5] += pe
    en[6] += pd
    return bad


@njit(**JIT_HOT)
def _project_rigid(c0, nc, rot, cons_r0, cons_dir, cons_kind, mb, inv, u, jr, mj, aa, lam):
    """u (6,) = (v_c, omega) projected onto J u = 0 in the mass metric:
    u -= M^-1 J^T lam, (J M^-1 J^T) lam = J u, J's rows the body's ``nc``
    constraints from ``c0`` (kind 0: d . (v_c + omega x r) = 0; kind 1:
    d . omega = 0).  Solved by a Cholesky factorisation that skips the
    pivots of redundant rows (several points of a body held in one
    direction: J M^-1 J^T is singular; its rows are combinations of the
    others', so their multiplier is 0).  40 Gauss-Seidel sweeps, used
    before, did not converge on such sets (3-15 % of a random start left on
    the thesis sled's rear bodies).  jr, mj (>= nc, 6), aa (>= nc, >= nc),
    lam (>= nc): scratch."""
    for k in range(nc):
        c = c0 + k
        dx, dy, dz = cons_dir[c, 0], cons_dir[c, 1], cons_dir[c, 2]
        if cons_kind[c] == 1:          # rotation about a fixed axis
            jr[k, 0] = 0.0
            jr[k, 1] = 0.0
            jr[k, 2] = 0.0
            cx, cy, cz = dx, dy, dz
        else:
            rx = rot[0, 0] * cons_r0[c, 0] + rot[0, 1] * cons_r0[c, 1] + rot[0, 2] * cons_r0[c, 2]
            ry = rot[1, 0] * cons_r0[c, 0] + rot[1, 1] * cons_r0[c, 1] + rot[1, 2] * cons_r0[c, 2]
            rz = rot[2, 0] * cons_r0[c, 0] + rot[2, 1] * cons_r0[c, 1] + rot[2, 2] * cons_r0[c, 2]
            jr[k, 0] = dx
            jr[k, 1] = dy
            jr[k, 2] = dz
            cx = ry * dz - rz * dy
            cy = rz * dx - rx * dz
            cz = rx * dy - ry * dx
        jr[k, 3] = cx
        jr[k, 4] = cy
        jr[k, 5] = cz
        mj[k, 0] = jr[k, 0] / mb
        mj[k, 1] = jr[k, 1] / mb
        mj[k, 2] = jr[k, 2] / mb
        mj[k, 3] = inv[0, 0] * cx + inv[0, 1] * cy + inv[0, 2] * cz
        mj[k, 4] = inv[1, 0] * cx + inv[1, 1] * cy + inv[1, 2] * cz
        mj[k, 5] = inv[2, 0] * cx + inv[2, 1] * cy + inv[2, 2] * cz
    dmax = 0.0
    for k in range(nc):
        for m in range(k + 1):
            s = 0.0
            for d in range(6):
                s += jr[k, d] * mj[m, d]
            aa[k, m] = s
        dmax = max(dmax, aa[k, k])
    tol = 1e-10 * dmax
    # lower Cholesky factor in place; a skipped pivot leaves its column zero
    for k in range(nc):
        s = aa[k, k]
        for j in range(k):
            s -= aa[k, j] * aa[k, j]
        if s <= tol:
            for i in range(k, nc):
                aa[i, k] = 0.0
            continue
        piv = math.sqrt(s)
        aa[k, k] = piv
        for i in range(k + 1, nc):
            t = aa[i, k]
            for j in range(k):
                t -= aa[i, j] * aa[k, j]
            aa[i, k] = t / piv
    for k in range(nc):              # forward: L y = J u
        if aa[k, k] == 0.0:
            lam[k] = 0.0
            continue
        t = 0.0
        for d in range(6):
            t += jr[k, d] * u[d]
        for j in range(k):
            t -= aa[k, j] * lam[j]
        lam[k] = t / aa[k, k]
    for k in range(nc - 1, -1, -1):  # backward: L^T lam = y
        if aa[k, k] == 0.0:
            lam[k] = 0.0
            continue
        t = lam[k]
        for i in range(k + 1, nc):
            t -= aa[i, k] * lam[i]
        lam[k] = t / aa[k, k]
    for k in range(nc):
        for d in range(6):
            u[d] -= lam[k] * mj[k, d]


@njit(**JIT)
def inv3(a, out):
    """out = a^-1 (3 x 3) by cofactors; returns det a (loops, not np.linalg:
    a LAPACK call costs ~15 us with the caches cold)."""
    c00 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
    c01 = a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]
    c02 = a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]
    det = a[0, 0] * c00 + a[1, 0] * c01 + a[2, 0] * c02
    out[0, 0] = c00 / det
    out[0, 1] = c01 / det
    out[0, 2] = c02 / det
    out[1, 0] = (a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]) / det
    out[1, 1] = (a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]) / det
    out[1, 2] = (a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]) / det
    out[2, 0] = (a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]) / det
    out[2, 1] = (a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]) / det
    out[2, 2] = (a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]) / det
    return det


@njit(**JIT)
def rigid_position_update(dt, rb_ptr, rb_node, rb_r0, rb_tie, rb_x, rb_v, rb_w, rb_rot, x, rot):
    """Advance the bodies and place their members: x_i = c + R r0_i,
    R_i = R (members tied in rotation; all start at the identity)."""
    for b in range(rb_x.shape[0]):
        rb_x[b, 0] += dt * rb_v[b, 0]
        rb_x[b, 1] += dt * rb_v[b, 1]
        rb_x[b, 2] += dt * rb_v[b, 2]
        rot_update(rb_rot[b], dt * rb_w[b, 0], dt * rb_w[b, 1], dt * rb_w[b, 2])
        for k in range(rb_ptr[b], rb_ptr[b + 1]):
            i = rb_node[k]
            for p in range(3):
                x[i, p] = rb_x[b, p] + (rb_rot[b, p, 0] * rb_r0[k, 0] + rb_rot[b, p, 1] * rb_r0[k, 1]
                                        + rb_rot[b, p, 2] * rb_r0[k, 2])
            if rb_tie[k]:
                for p in range(3):
                    for q in range(3):
                        rot[i, p, q] = rb_rot[b, p, q]


# ----------------------------------------------------------------- shells
@njit(**JIT_HOT)
def _local(x, v, w, i, n1, e1x, e1y, e1z, e2x, e2y, e2z, e3x, e3y, e3z):
    """Node i in the element frame: (lx, ly) of x_i - x_n1, (vx, vy, vz) of
    v_i, (tx, ty) of omega_i."""
    px = x[i, 0] - x[n1, 0]
    py = x[i, 1] - x[n1, 1]
    pz = x[i, 2] - x[n1, 2]
    return (px * e1x + py * e1y + pz * e1z,
            px * e2x + py * e2y + pz * e2z,
            v[i, 0] * e1x + v[i, 1] * e1y + v[i, 2] * e1z,
            v[i, 0] * e2x + v[i, 1] * e2y + v[i, 2] * e2z,
            v[i, 0] * e3x + v[i, 1] * e3y + v[i, 2] * e3z,
            w[i, 0] * e1x + w[i, 1] * e1y + w[i, 2] * e1z,
            w[i, 0] * e2x + w[i, 1] * e2y + w[i, 2] * e2z)


@njit(**JIT_HOT)
def _edge2(x, i, j):
    """Squared length of the edge i-j [m²]."""
    qx = x[j, 0] - x[i, 0]
    qy = x[j, 1] - x[i, 1]
    qz = x[j, 2] - x[i, 2]
    return qx * qx + qy * qy + qz * qz


@njit(**JIT_HOT)
def _node_force(area, b1, b2, qz, nx_, ny_, nxy, mx_, my_, mxy, qx_, qy_):
    """Local nodal force (fx, fy, fz) and moments (mx, my) of the resultants
    through the node's B coefficients."""
    return (area * (b1 * nx_ + b2 * nxy),
            area * (b2 * ny_ + b1 * nxy),
            area * (b1 * qx_ + b2 * qy_),
            area * (-b2 * my_ - b1 * mxy - qz * qy_),
            area * (b1 * mx_ + b2 * mxy + qz * qx_))


@njit(**JIT_HOT)
def _scatter(i, fx, fy, fz, mxl, myl, f_int, m_int, e1x, e1y, e1z, e2x, e2y, e2z, e3x, e3y, e3z):
    """Add the local force (fx, fy, fz) and moment (mxl, myl about e1, e2)
    at node i, rotated to the global axes."""
    f_int[i, 0] += fx * e1x + fy * e2x + fz * e3x
    f_int[i, 1] += fx * e1y + fy * e2y + fz * e3y
    f_int[i, 2] += fx * e1z + fy * e2z + fz * e3z
    m_int[i, 0] += mxl * e1x + myl * e2x
    m_int[i, 1] += mxl * e1y + myl * e2y
    m_int[i, 2] += mxl * e1z + myl * e2z


@njit(**JIT_HOT)
def shell_forces(x, v, w, conn, thick, e_mod, nu, rho, bend, hgc, dt, sres, f_int, m_int, hg_f, hg_m):
    """Belytschko-Lin-Tsay one-point quadrilateral shell, elastic resultant
    form (Belytschko, Lin & Tsay, CMAME 42, 1984; LS-DYNA Theory Manual,
    "Belytschko-Tsay shell"), with viscous hourglass control after
    Belytschko & Tsay, IJNME 19 (1983) / Flanagan & Belytschko, IJNME 17
    (1981).  Triangles are degenerate quads (node 4 = node 3, no hourglass).

    Corotational frame: e3 along the diagonal cross product, e1 along edge
    1-2 projected, e2 = e3 x e1.  Velocity strains at the centre from v^{n-1/2}
    and omega^{n-1/2}; resultants sres (n_shell, 8) = Nx, Ny, Nxy [N/m], Mx,
    My, Mxy [N], Qx, Qy [N/m] are integrated in rate form in that frame
    (N += dt t C eps', M += dt bend t³/12 C kappa', Q += dt 5/6 G t gamma').
    Hourglass: gamma_I = (h_I - (h.x) b1_I - (h.y) b2_I)/2, h = (1,-1,1,-1);
    resisting forces c q' gamma_I with c = hgc rho c_p t sqrt(A) for the
    membrane and normal modes and c (t²/12 + A/8) for the two rotation modes.
    The hourglass forces / moments are also added to hg_f / hg_m (n_node, 3,
    global) so that the caller can book their work with the same rule as
    the work of f_int (the hourglass share of it).
    Returns (dt_min [s] = min A / max edge / c_p (2A/max edge for
    triangles), its element, hourglass power at v^{n-1/2} [W]).
    Written with scalars per node (no scratch arrays: ~15 % faster)."""
    dtmin = 1e30
    imin = -1
    php = 0.0
    for e in range(conn.shape[0]):
        n1 = conn[e, 0]
        n2 = conn[e, 1]
        n3 = conn[e, 2]
        n4 = conn[e, 3]
        tri = n3 == n4
        d1x = x[n3, 0] - x[n1, 0]
        d1y = x[n3, 1] - x[n1, 1]
        d1z = x[n3, 2] - x[n1, 2]
        d2x = x[n4, 0] - x[n2, 0]
        d2y = x[n4, 1] - x[n2, 1]
        d2z = x[n4, 2] - x[n2, 2]
        if tri:
            d2x = x[n3, 0] - x[n2, 0]
            d2y = x[n3, 1] - x[n2, 1]
            d2z = x[n3, 2] - x[n2, 2]
        e3x = d1y * d2z - d1z * d2y
        e3y = d1z * d2x - d1x * d2z
        e3z = d1x * d2y - d1y * d2x
        s3 = math.sqrt(e3x * e3x + e3y * e3y + e3z * e3z)
        e3x /= s3
        e3y /= s3
        e3z /= s3
        ax = x[n2, 0] - x[n1, 0]
        ay = x[n2, 1] - x[n1, 1]
        az = x[n2, 2] - x[n1, 2]
        dd = ax * e3x + ay * e3y + az * e3z
        e1x = ax - dd * e3x
        e1y = ay - dd * e3y
        e1z = az - dd * e3z
        s1 = math.sqrt(e1x * e1x + e1y * e1y + e1z * e1z)
        e1x /= s1
        e1y /= s1
        e1z /= s1
        e2x = e3y * e1z - e3z * e1y
        e2y = e3z * e1x - e3x * e1z
        e2z = e3x * e1y - e3y * e1x
        lx0, ly0, vx0, vy0, vz0, tx0, ty0 = _local(x, v, w, n1, n1, e1x, e1y, e1z, e2x, e2y, e2z, e3x, e3y, e3z)
        lx1, ly1, vx1, vy1, vz1, tx1, ty1 = _local(x, v, w, n2, n1, e1x, e1y, e1z, e2x, e2y, e2z, e3x, e3y, e3z)
        lx2, ly2, vx2, vy2, vz2, tx2, ty2 = _local(x, v, w, n3, n1, e1x, e1y, e1z, e2x, e2y, e2z, e3x, e3y, e3z)
        lx3, ly3, vx3, vy3, vz3, tx3, ty3 = _local(x, v, w, n4, n1, e1x, e1y, e1z, e2x, e2y, e2z, e3x, e3y, e3z)
        emax = max(max(_edge2(x, n1, n2), _edge2(x, n2, n3)), max(_edge2(x, n3, n4), _edge2(x, n4, n1)))
        a2 = (lx2 - lx0) * (ly3 - ly1) - (lx3 - lx1) * (ly2 - ly0)
        area = 0.5 * a2
        b10 = (ly1 - ly3) / a2
        b11 = (ly2 - ly0) / a2
        b12 = (ly3 - ly1) / a2
        b13 = (ly0 - ly2) / a2
        b20 = (lx3 - lx1) / a2
        b21 = (lx0 - lx2) / a2
        b22 = (lx1 - lx3) / a2
        b23 = (lx2 - lx0) / a2
        exx = b10 * vx0 + b11 * vx1 + b12 * vx2 + b13 * vx3
        eyy = b20 * vy0 + b21 * vy1 + b22 * vy2 + b23 * vy3
        gxy = (b20 * vx0 + b21 * vx1 + b22 * vx2 + b23 * vx3
               + b10 * vy0 + b11 * vy1 + b12 * vy2 + b13 * vy3)
        kxx = b10 * ty0 + b11 * ty1 + b12 * ty2 + b13 * ty3
        kyy = -(b20 * tx0 + b21 * tx1 + b22 * tx2 + b23 * tx3)
        kxy = (b20 * ty0 + b21 * ty1 + b22 * ty2 + b23 * ty3
               - (b10 * tx0 + b11 * tx1 + b12 * tx2 + b13 * tx3))
        gxz = b10 * vz0 + b11 * vz1 + b12 * vz2 + b13 * vz3
        gyz = b20 * vz0 + b21 * vz1 + b22 * vz2 + b23 * vz3
        if tri:          # node 3 once in the mean rotation
            gxz += (ty0 + ty1 + ty2) / 3.0
            gyz -= (tx0 + tx1 + tx2) / 3.0
        else:
            gxz += 0.25 * (ty0 + ty1 + ty2 + ty3)
            gyz -= 0.25 * (tx0 + tx1 + tx2 + tx3)
        t = thick[e]
        em = e_mod[e]
        pn = nu[e]
        c11 = em / (1.0 - pn * pn)
        c12 = pn * c11
        c33 = 0.5 * (1.0 - pn) * c11
        gs = 5.0 / 6.0 * 0.5 * em / (1.0 + pn) * t
        sres[e, 0] += dt * t * (c11 * exx + c12 * eyy)
        sres[e, 1] += dt * t * (c12 * exx + c11 * eyy)
        sres[e, 2] += dt * t * c33 * gxy
        bf = bend[e] * t * t * t / 12.0
        if bf > 0.0:
            sres[e, 3] += dt * bf * (c11 * kxx + c12 * kyy)
            sres[e, 4] += dt * bf * (c12 * kxx + c11 * kyy)
            sres[e, 5] += dt * bf * c33 * kxy
            sres[e, 6] += dt * gs * gxz
            sres[e, 7] += dt * gs * gyz
        nx_ = sres[e, 0]
        ny_ = sres[e, 1]
        nxy = sres[e, 2]
        mx_ = sres[e, 3]
        my_ = sres[e, 4]
        mxy = sres[e, 5]
        qx_ = sres[e, 6]
        qy_ = sres[e, 7]
        cp = math.sqrt(em / (rho[e] * (1.0 - pn * pn)))
        qz = 1.0 / 3.0 if tri else 0.25
        f0 = _node_force(area, b10, b20, qz, nx_, ny_, nxy, mx_, my_, mxy, qx_, qy_)
        f1 = _node_force(area, b11, b21, qz, nx_, ny_, nxy, mx_, my_, mxy, qx_, qy_)
        if tri:      # node 4 = node 3: its B shares go to node 3, without a second qz term
            f2 = _node_force(area, b12 + b13, b22 + b23, qz, nx_, ny_, nxy, mx_, my_, mxy, qx_, qy_)
            f3 = (0.0, 0.0, 0.0, 0.0, 0.0)
        else:
            f2 = _node_force(area, b12, b22, qz, nx_, ny_, nxy, mx_, my_, mxy, qx_, qy_)
            f3 = _node_force(area, b13, b23, qz, nx_, ny_, nxy, mx_, my_, mxy, qx_, qy_)
        if not tri and hgc[e] > 0.0:
            hx = lx0 - lx1 + lx2 - lx3
            hy = ly0 - ly1 + ly2 - ly3
            cm = hgc[e] * rho[e] * cp * t * math.sqrt(area)
            cr = cm * (t * t / 12.0 + area / 8.0)
            g0 = 0.5 * (1.0 - hx * b10 - hy * b20)
            g1 = 0.5 * (-1.0 - hx * b11 - hy * b21)
            g2 = 0.5 * (1.0 - hx * b12 - hy * b22)
            g3 = 0.5 * (-1.0 - hx * b13 - hy * b23)
            hgx = g0 * vx0 + g1 * vx1 + g2 * vx2 + g3 * vx3
            hgy = g0 * vy0 + g1 * vy1 + g2 * vy2 + g3 * vy3
            hgz = g0 * vz0 + g1 * vz1 + g2 * vz2 + g3 * vz3
            hgtx = g0 * tx0 + g1 * tx1 + g2 * tx2 + g3 * tx3
            hgty = g0 * ty0 + g1 * ty1 + g2 * ty2 + g3 * ty3
            php += cm * (hgx * hgx + hgy * hgy + hgz * hgz) + cr * (hgtx * hgtx + hgty * hgty)
            # hourglass forces (local) per node: g_k (cm hg, cr hgt)
            hfx = cm * hgx
            hfy = cm * hgy
            hfz = cm * hgz
            hmx = cr * hgtx
            hmy = cr * hgty
            _scatter(n1, g0 * hfx, g0 * hfy, g0 * hfz, g0 * hmx, g0 * hmy, hg_f, hg_m,
                     e1x, e1y, e1z, e2x, e2y, e2z, e3x, e3y, e3z)
            _scatter(n2, g1 * hfx, g1 * hfy, g1 * hfz, g1 * hmx, g1 * hmy, hg_f, hg_m,
                     e1x, e1y, e1z, e2x, e2y, e2z, e3x, e3y, e3z)
            _scatter(n3, g2 * hfx, g2 * hfy, g2 * hfz, g2 * hmx, g2 * hmy, hg_f, hg_m,
                     e1x, e1y, e1z, e2x, e2y, e2z, e3x, e3y, e3z)
            _scatter(n4, g3 * hfx, g3 * hfy, g3 * hfz, g3 * hmx, g3 * hmy, hg_f, hg_m,
                     e1x, e1y, e1z, e2x, e2y, e2z, e3x, e3y, e3z)
            f0 = (f0[0] + g0 * hfx, f0[1] + g0 * hfy, f0[2] + g0 * hfz, f0[3] + g0 * hmx, f0[4] + g0 * hmy)
            f1 = (f1[0] + g1 * hfx, f1[1] + g1 * hfy, f1[2] + g1 * hfz, f1[3] + g1 * hmx, f1[4] + g1 * hmy)
            f2 = (f2[0] + g2 * hfx, f2[1] + g2 * hfy, f2[2] + g2 * hfz, f2[3] + g2 * hmx, f2[4] + g2 * hmy)
            f3 = (f3[0] + g3 * hfx, f3[1] + g3 * hfy, f3[2] + g3 * hfz, f3[3] + g3 * hmx, f3[4] + g3 * hmy)
        _scatter(n1, f0[0], f0[1], f0[2], f0[3], f0[4], f_int, m_int, e1x, e1y, e1z, e2x, e2y, e2z, e3x, e3y, e3z)
        _scatter(n2, f1[0], f1[1], f1[2], f1[3], f1[4], f_int, m_int, e1x, e1y, e1z, e2x, e2y, e2z, e3x, e3y, e3z)
        _scatter(n3, f2[0], f2[1], f2[2], f2[3], f2[4], f_int, m_int, e1x, e1y, e1z, e2x, e2y, e2z, e3x, e3y, e3z)
        if not tri:
            _scatter(n4, f3[0], f3[1], f3[2], f3[3], f3[4], f_int, m_int, e1x, e1y, e1z, e2x, e2y, e2z, e3x, e3y, e3z)
        ls = area / math.sqrt(emax)
        if tri:
            ls = 2.0 * ls
        dte = ls / cp
        if dte < dtmin:
            dtmin = dte
            imin = e
    return dtmin, imin, php


@njit(**JIT)
def rotation_vectors(rot, sel, out):
    """out[k] = rotation vector of rot[sel[k]] (output helper)."""
    for k in range(sel.shape[0]):
        a, b, c = rot_log(rot[sel[k]])
        out[k, 0] = a
        out[k, 1] = b
        out[k, 2] = c
