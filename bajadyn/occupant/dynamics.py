"""Articulated-body dynamics in joint coordinates (numba kernels).

Formulation
-----------
Reduced (joint) coordinates, one kinematic tree per ATB body, solved by
Featherstone's articulated-body algorithm (ABA; *Rigid Body Dynamics
Algorithms*, 2008, §7.3, Table 7.1) in segment (body) coordinates with each
segment's origin at its CG.  Joints are exactly satisfied at every step, so
there is no constraint drift and no stabilisation parameter; the cost is
O(n_seg).  Spatial vectors are (angular; linear); spatial inertia at the CG
is diag(I_c, m 1).  Gravity enters as a fictitious base acceleration
(-g) of the inertial frame (Featherstone §5.3).

External forces (contacts, belts, ``f_ext``/``m_ext`` from a coupled FE code)
are accumulated per body in inertial axes, moments about the body origin,
and enter the ABA as body-frame spatial forces.  Joint torques (springs,
stops, viscous and Coulomb terms, locks) are generalised forces.

Joint torque law (occupant.md §5.6; B.4 / B.5)
----------------------------------------------
For an angle x (pin angle, ball flexure θ >= 0, ball torsion ψ) with
coefficients k1, k2, k3, energy-dissipation E and stop angle x_s::

    T(x) = k1 x + sign(x) (k2 e^2 + k3 e^3),   e = max(|x| - x_s, 0)

and, while unloading inside the stop region (x ẋ < 0, e > 0), the stop
part is multiplied by (1 - E).  The torque acts against the angle: on the
child about the flexure axis n = unit(z_p x z_c) (dθ = n·dω) and about
g = (z_p + z_c) / (1 + z_p·z_c) for torsion (dψ = g·dω, the twist of a
swing-twist split about the joint z axis), so spring torques are exactly
conservative.  Viscous -c ω_rel and Coulomb -f ω_rel/|ω_rel| s(|ω_rel|/ω_f),
s(x) = x (2 - x) below x = 1 and 1 above (ATB VISCOS), act on the whole
relative angular velocity (B.5.a, axis 0 values).

Euler joints (ATB EJOINT/EULRAD; type 4, or <= -4 with IEULER = 0) have
ball kinematics; the joint rotation is split as Rz(P) Rx(N) Rz(S)
(precession, nutation, spin) and each angle, measured from the B.3.b
centre angles, gets its own B.4 spring/stop law and B.5 viscous/Coulomb
terms (axis 0, 1, 2), applied about the Euler axes (parent joint z, line
of nodes, child joint z) as ATB does (:func:`euler_joint_torque`).  About
those non-orthogonal axes the spring torques are exactly conservative only
when one of the precession/spin springs is unloaded or N = ±90°.

E.7 torque tables (B.4 first value -k; :func:`torque_table`, ATB FNTERP):
the ball flexure torque is F(θ, φ) (bilinear in θ and the periodic
azimuth φ, clipped at 0); torsion, pin and Euler angles x use
sign(x) F(|x|, 0 or -π) (:func:`table_axis_torque`).  A table replaces the
polynomial spring and stop of that axis; B.5 damping still applies.

Locks (ATB UPDATE_JOINTS / UPDATE_EULER_JOINTS, B.5 fields 4-6, per
joint for pins and balls of type ±1/±2/±3, per axis for Euler joints):
a locked joint (axis) unlocks when the torque it transmits exceeds the
B.5 "max torque for a locked joint" (``joint_lock_torque``; 0 = never);
an unlocked one locks when its torque falls below the "min torque for an
unlocked joint" (``joint_unlock_torque``), or, if that is 0, when its
relative speed falls below the "min angular velocity" (``joint_unlock_speed``).
Negative B.3 types start locked (Euler: IEULER = 11 + type picks the locked
axes).  Switches happen only on committed evaluations.  While locked, a
stiff spring-damper (frequency ``lock_stiffness``, 20 % of critical
damping) holds the pose captured at locking and replaces the joint's (the
axis's) spring and damping torque, on the child's moment of inertia about
the joint centre (pin: about the pin axis; ball: the mean of the three;
Euler axis: about that axis).  Pins/balls are held on the relative
rotation vector; an Euler axis on its wrapped angle, the holding torque
acting along the dual-basis vector of that axis (so it does no work on
the free Euler rates: an ideal lock, unlike the springs about the Euler
axes).  ATB's locking impulse (IMPLS2, which zeroes the relative
velocity) is not applied: the damper absorbs it.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..jit_cache import kernel_only
from .contact import _apply, _plane_contacts, _point_velocity, _segment_contacts
from .harness import _belt_forces
from .refs import as_ref, entry, unliteral
from .rotations import (axis_rotation, mm3, mmt3, mtm3, mtv3, mv3, quat_integrate,
                        quat_to_rot, rot_to_quat, skew)

__all__ = ["kinematics", "joint_forces", "aba", "forward", "step_euler", "advance",
           "vehicle_motion", "spring_torque", "euler_angles", "euler_joint_torque",
           "torque_table", "table_axis_torque", "contact_impulses", "impulse_at",
           "belt_forces_on_state"]


# ---------------------------------------------------------------- kinematics --
@njit(cache=True, nogil=True)
def rel_rotation(jt, a, jframe_parent, jframe_child, qpos):
    """Q (3, 3): a segment's axes in its parent's axes (joint type ``jt``,
    qpos address ``a``, joint frames (3, 3) in parent and own axes)."""
    if jt == 1:
        return quat_to_rot(qpos[a:a + 4])
    return mmt3(mm3(jframe_parent, axis_rotation(2, qpos[a])), jframe_child)


@kernel_only
def _kinematics(ka, qpos, qvel, body_pos, body_rot, body_vel, body_omega, seg_qrel):
    """Segment CG positions, axes, CG velocities and angular velocities
    (inertial) from the joint coordinates; parents come before children."""
    for s in range(ka.n_seg):
        jt = ka.seg_jtype[s]
        qa = ka.seg_qadr[s]
        da = ka.seg_dadr[s]
        if jt == 0:
            r = quat_to_rot(qpos[qa + 3:qa + 7])
            w = mv3(r, qvel[da:da + 3])
            v = mv3(r, qvel[da + 3:da + 6])
            for i in range(3):
                body_pos[s, i] = qpos[qa + i]
                body_omega[s, i] = w[i]
                body_vel[s, i] = v[i]
                for j in range(3):
                    body_rot[s, i, j] = r[i, j]
            continue
        p = ka.seg_parent[s]
        if p < 0:
            p = ka.seg_anchor[s]     # anchored base: "parent" is its anchor body
        q = rel_rotation(jt, qa, ka.seg_jframe_parent[s], ka.seg_jframe_child[s], qpos)
        r = mm3(body_rot[p], q)
        for i in range(3):
            for j in range(3):
                seg_qrel[s, i, j] = q[i, j]
                body_rot[s, i, j] = r[i, j]
        rp = mv3(body_rot[p], ka.seg_jloc_parent[s])
        rc = mv3(r, ka.seg_jloc_child[s])
        for i in range(3):
            body_pos[s, i] = body_pos[p, i] + rp[i] - rc[i]
        if jt == 1:
            wl = qvel[da:da + 3].copy()
        else:
            wl = ka.seg_pin_axis[s] * qvel[da]
        w = body_omega[p] + mv3(r, wl)
        wp = body_omega[p]
        for i in range(3):
            body_omega[s, i] = w[i]
            body_vel[s, i] = body_vel[p, i]
        body_vel[s, 0] += wp[1] * rp[2] - wp[2] * rp[1] - (w[1] * rc[2] - w[2] * rc[1])
        body_vel[s, 1] += wp[2] * rp[0] - wp[0] * rp[2] - (w[2] * rc[0] - w[0] * rc[2])
        body_vel[s, 2] += wp[0] * rp[1] - wp[1] * rp[0] - (w[0] * rc[1] - w[1] * rc[0])


# -------------------------------------------------------------- joint torques --
@njit(cache=True, nogil=True)
def spring_torque(k1, k2, k3, diss, stop, x, xdot):
    """ATB joint spring torque magnitude T(x) (see module docstring)."""
    t = k1 * x
    e = abs(x) - stop
    if e > 0.0 and (k2 != 0.0 or k3 != 0.0):
        ts = k2 * e * e + k3 * e * e * e
        if x * xdot < 0.0:
            ts *= (1.0 - diss)
        t += math.copysign(ts, x)
    return t


@njit(cache=True, nogil=True)
def _coulomb_sat(wn, wf):
    """Fraction of the full Coulomb torque at relative speed ``wn`` (ATB
    VISCOS): x (2 - x) below the B.5 speed ``wf``, x = wn / wf; 1 above."""
    if wf <= 0.0 or wn >= wf:
        return 1.0
    x = wn / wf
    return x * (2.0 - x)


@njit(cache=True, nogil=True)
def _damping(c, f, wf, w, out):
    wn = math.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2)
    for i in range(3):
        out[i] = -c * w[i]
    if f > 0.0 and wn > 0.0:
        sat = _coulomb_sat(wn, wf)
        for i in range(3):
            out[i] -= f * sat * w[i] / wn


@njit(cache=True, nogil=True)
def _wrap(a):
    """Angle ``a`` (rad) wrapped into (-pi, pi]."""
    a = a - 2.0 * math.pi * math.floor(a / (2.0 * math.pi))
    if a > math.pi:
        a -= 2.0 * math.pi
    elif a <= -math.pi:
        a += 2.0 * math.pi
    return a


@njit(cache=True, nogil=True)
def euler_angles(qj, center):
    """ATB Euler-joint angles of the joint rotation ``qj`` (3, 3: child joint
    axes in parent joint axes) = Rz(P) Rx(N) Rz(S) (EULRAD: D = D(S) D(N)
    D(P), precession P about the parent joint z, nutation N about the line
    of nodes, spin S about the child joint z).  Of the two solutions
    (N, P, S) and (-N, P + pi, S + pi) the one nearer ``center`` (3,) is
    taken (ATB keeps the one nearer the previous angles).  Returns the full
    angles (P, N, S), rad.  At N = 0 or pi (gimbal lock) the combined angle
    goes to P and S stays at its centre."""
    c33 = max(-1.0, min(1.0, qj[2, 2]))
    nut = math.acos(c33)
    if math.sin(nut) < 1e-9:
        spin = center[2]
        if c33 > 0.0:
            prec = math.atan2(qj[1, 0], qj[0, 0]) - spin
        else:
            prec = math.atan2(qj[1, 0], -qj[0, 0]) + spin
        return center[0] + _wrap(prec - center[0]), nut, spin
    prec = math.atan2(qj[0, 2], -qj[1, 2])
    spin = math.atan2(qj[2, 0], qj[2, 1])
    d1 = (_wrap(prec - center[0]) ** 2 + _wrap(nut - center[1]) ** 2
          + _wrap(spin - center[2]) ** 2)
    d2 = (_wrap(prec + math.pi - center[0]) ** 2 + _wrap(-nut - center[1]) ** 2
          + _wrap(spin + math.pi - center[2]) ** 2)
    if d2 < d1:
        return (center[0] + _wrap(prec + math.pi - center[0]), -nut,
                center[2] + _wrap(spin + math.pi - center[2]))
    return (center[0] + _wrap(prec - center[0]), nut,
            center[2] + _wrap(spin - center[2]))


@njit(cache=True, nogil=True)
def _axis_damping(c, f, wf, xd):
    """Viscous + Coulomb torque magnitude (acting against ``xd``) of one axis."""
    t = c * xd
    if f > 0.0 and xd != 0.0:
        sat = _coulomb_sat(abs(xd), wf)
        t += math.copysign(f * sat, xd)
    return t


@kernel_only
def _torque_table(ka, k, theta, phi):
    """E.7 joint torque table ``k`` at flexure angle ``theta`` (rad, clipped
    to [0, pi]) and azimuth ``phi`` (rad, periodic), N m (ATB FNTERP).

    NPHI azimuth sets at phi_i = -pi + i 2 pi / NPHI, set NPHI = set 0; in
    each set linear interpolation on the NTHETA equally spaced angles
    0..pi (NTHETA > 0) or the polynomial sum c_n (theta - theta0)^n, 0 for
    theta < theta0 (NTHETA < 0); then linear interpolation between the two
    neighbouring sets.  A negative result is 0 (a dead band)."""
    nth = ka.tab_n_theta[k]
    nphi = ka.tab_n_phi[k]
    n = abs(nth)
    d = ka.tab_data
    adr = ka.tab_adr[k]
    ph = phi + math.pi
    ph = ph - 2.0 * math.pi * math.floor(ph / (2.0 * math.pi))
    xnp = ph / (2.0 * math.pi) * nphi
    np1 = int(math.floor(xnp))
    if np1 >= nphi:
        np1 = nphi - 1
    np2 = np1 + 1
    if np2 >= nphi:
        np2 = 0
    rp2 = xnp - np1
    rp1 = 1.0 - rp2
    a1 = adr + np1 * n
    a2 = adr + np2 * n
    if nth > 0:
        th = min(max(theta, 0.0), math.pi)
        xnt = th / math.pi * (n - 1)
        i = int(math.floor(xnt))
        if i > n - 2:
            i = n - 2
        rt2 = xnt - i
        rt1 = 1.0 - rt2
        g1 = rt1 * d[a1 + i] + rt2 * d[a1 + i + 1]
        g2 = rt1 * d[a2 + i] + rt2 * d[a2 + i + 1]
    else:
        t1 = theta - d[a1]
        t2 = theta - d[a2]
        g1 = 0.0
        g2 = 0.0
        for m in range(n - 1, 0, -1):
            g1 = t1 * (d[a1 + m] + g1)
            g2 = t2 * (d[a2 + m] + g2)
        if t1 < 0.0:
            g1 = 0.0
        if t2 < 0.0:
            g2 = 0.0
    f = rp1 * g1 + rp2 * g2
    return f if f > 0.0 else 0.0


@njit(cache=True, nogil=True)
def _torque_table_entry(ka, k, theta, phi):
    """:func:`_torque_table` callable from Python (tests, twins).  The kernels
    call the wrapper-free one: numba would otherwise compile the CPython
    unboxing code of ``ka``'s arrays with every caller."""
    return _torque_table(ka, k, theta, phi)


@kernel_only
def _table_axis_torque(ka, k, x):
    """Signed torque of table ``k`` on a one-angle axis (torsion, pin, an
    Euler angle) at angle ``x``: sign(x) F(|x|, 0) for x >= 0, with the
    azimuth -pi for x < 0 (ATB VISPR / EJOINT_TORQUE)."""
    if x >= 0.0:
        return _torque_table(ka, k, x, 0.0)
    return -_torque_table(ka, k, -x, -math.pi)


@njit(cache=True, nogil=True)
def _table_axis_torque_entry(ka, k, x):
    """:func:`_table_axis_torque` callable from Python (tests, twins).  The kernels
    call the wrapper-free one: numba would otherwise compile the CPython
    unboxing code of ``ka``'s arrays with every caller."""
    return _table_axis_torque(ka, k, x)


@kernel_only
def euler_joint_torque(ka, j, jp, jc, wrel, taxis, angle, rate, axes):
    """Per-axis torques of Euler joint ``j`` with joint axes ``jp``/``jc``
    (3, 3, inertial) and relative angular velocity ``wrel``.

    Fills ``taxis`` (3,): the scalar torque T_i of each axis (the child gets
    -sum T_i a_i), ``angle`` (3,): (P, N, S) - centre (rad), ``rate`` (3,):
    the Euler rates (rad/s) and ``axes`` (3, 3): rows a1 = parent joint z,
    a2 = line of nodes, a3 = child joint z (inertial).

    ATB EJOINT: per axis i the spring/stop law of B.4 (axis i of
    ``joint_spring``, ``joint_stop``, ``joint_dissipation``) or the E.7
    table ``joint_table[j, i]`` on the angle from the centre, plus B.5
    viscous and Coulomb terms on the Euler rate.  The rates are the
    components of ``wrel`` in the basis (a1, a2, a3)."""
    qj = mtm3(jp, jc)
    cen = ka.joint_center[j]
    prec, nut, spin = euler_angles(qj, cen)
    a1 = jp[:, 2].copy()
    a3 = jc[:, 2].copy()
    cp = math.cos(prec); sp = math.sin(prec)
    a2 = np.empty(3)
    for i in range(3):
        a2[i] = jp[i, 0] * cp + jp[i, 1] * sp
    # dual basis: rate_i = (a_j x a_k) . w / [a_i . (a_j x a_k)]
    c23 = np.empty(3); c12 = np.empty(3)
    c23[0] = a2[1] * a3[2] - a2[2] * a3[1]
    c23[1] = a2[2] * a3[0] - a2[0] * a3[2]
    c23[2] = a2[0] * a3[1] - a2[1] * a3[0]
    c12[0] = a1[1] * a2[2] - a1[2] * a2[1]
    c12[1] = a1[2] * a2[0] - a1[0] * a2[2]
    c12[2] = a1[0] * a2[1] - a1[1] * a2[0]
    trip = a1[0] * c23[0] + a1[1] * c23[1] + a1[2] * c23[2]
    rn = a2[0] * wrel[0] + a2[1] * wrel[1] + a2[2] * wrel[2]
    if abs(trip) > 1e-9:
        rp = (c23[0] * wrel[0] + c23[1] * wrel[1] + c23[2] * wrel[2]) / trip
        rs = (c12[0] * wrel[0] + c12[1] * wrel[1] + c12[2] * wrel[2]) / trip
    else:
        rp = 0.5 * (a1[0] * wrel[0] + a1[1] * wrel[1] + a1[2] * wrel[2])
        rs = rp
    angle[0] = prec - cen[0]; angle[1] = nut - cen[1]; angle[2] = spin - cen[2]
    rate[0] = rp; rate[1] = rn; rate[2] = rs
    for k in range(3):
        axes[0, k] = a1[k]; axes[1, k] = a2[k]; axes[2, k] = a3[k]
    for i in range(3):
        kt = ka.joint_table[j, i]
        if kt >= 0:
            t = _table_axis_torque(ka, kt, angle[i])
        else:
            t = spring_torque(ka.joint_spring[j, i, 0], ka.joint_spring[j, i, 1],
                              ka.joint_spring[j, i, 2], ka.joint_dissipation[j, i],
                              ka.joint_stop[j, i], angle[i], rate[i])
        t += _axis_damping(ka.joint_viscous[j, i], ka.joint_coulomb[j, i],
                           ka.joint_coulomb_speed[j, i], rate[i])
        taxis[i] = t


@kernel_only
def _axis_inertia(ka, s, rc, ax):
    """Moment of inertia (kg m^2) of segment ``s`` (axes ``rc``) about the
    line along unit ``ax`` (inertial) through its joint centre."""
    al = mtv3(rc, ax)
    ia = 0.0
    for i in range(3):
        for k in range(3):
            ia += al[i] * ka.seg_inertia[s, i, k] * al[k]
    r = ka.seg_jloc_child[s]
    r2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
    ra = r[0] * al[0] + r[1] * al[1] + r[2] * al[2]
    return ia + ka.seg_mass[s] * (r2 - ra * ra)


@kernel_only
def _euler_locks(ka, s, j, rc, joint_lock, joint_lock_q, commit, taxis, angle, rate, axes,
                 tq):
    """Per-axis lock/unlock of Euler joint ``j`` (ATB UPDATE_EULER_JOINTS)
    and its torque on the child, added to ``tq``: a locked axis drops its
    spring/damping torque and is held at its captured angle by a stiff
    spring-damper (frequency ``lock_stiffness`` on the segment's inertia
    about that axis through the joint centre, 20 % damping)."""
    lk = joint_lock[j]
    om = ka.lock_stiffness
    was = lk
    t = np.empty(3)
    for i in range(3):
        bit = 1 << i
        cap = 8 << i
        if (lk & bit) != 0 and (lk & cap) == 0:
            joint_lock_q[j, i] = angle[i]
            lk |= cap
        if (lk & bit) != 0:
            ax = axes[i].copy()
            ia = _axis_inertia(ka, s, rc, ax)
            t[i] = om * om * ia * _wrap(angle[i] - joint_lock_q[j, i]) + 0.4 * om * ia * rate[i]
        else:
            t[i] = taxis[i]
    # a free axis torque acts about its Euler axis (as ATB's springs); a
    # held axis about its dual-basis vector d_i (d_i . a_k = delta_ik), so
    # that the hold does no work on the free Euler rates (an ideal lock)
    dual = np.empty((3, 3))
    for i in range(3):
        i1 = (i + 1) % 3; i2 = (i + 2) % 3
        dual[i, 0] = axes[i1, 1] * axes[i2, 2] - axes[i1, 2] * axes[i2, 1]
        dual[i, 1] = axes[i1, 2] * axes[i2, 0] - axes[i1, 0] * axes[i2, 2]
        dual[i, 2] = axes[i1, 0] * axes[i2, 1] - axes[i1, 1] * axes[i2, 0]
    trip = axes[0, 0] * dual[0, 0] + axes[0, 1] * dual[0, 1] + axes[0, 2] * dual[0, 2]
    for i in range(3):
        use_dual = (lk & (1 << i)) != 0 and abs(trip) > 1e-6
        for k in range(3):
            v = dual[i, k] / trip if use_dual else axes[i, k]
            tq[k] -= t[i] * v
    if commit and ka.joint_lockable[j] == 1:
        for i in range(3):
            bit = 1 << i
            # ATB tests the joint torque projected on each Euler axis
            tt = abs(tq[0] * axes[i, 0] + tq[1] * axes[i, 1] + tq[2] * axes[i, 2])
            if (was & bit) != 0:
                t1 = ka.joint_lock_torque[j, i]
                if t1 > 0.0 and tt > t1:
                    lk &= ~(bit | (8 << i))
            else:
                t2 = ka.joint_unlock_torque[j, i]
                t3 = ka.joint_unlock_speed[j, i]
                if (t2 > 0.0 and tt < t2) or (t2 == 0.0 and t3 > 0.0 and abs(rate[i]) < t3):
                    lk |= bit | (8 << i)
                    joint_lock_q[j, i] = angle[i]
    joint_lock[j] = lk


@kernel_only
def joint_forces(ka, qpos, qvel, body_rot, body_omega, joint_lock, joint_lock_q, commit,
                 tau, joint_angle, joint_torque):
    """Generalised joint forces ``tau`` (n_dof,) and, per joint, the angles
    (θ, φ, ψ) / (pin angle, 0, 0) / (P, N, S) - centre in rad and the torque
    on the child (inertial axes, N m).  Updates the lock state
    ``joint_lock``/``joint_lock_q`` (see the module docstring; the switches
    only when ``commit``)."""
    for i in range(tau.shape[0]):
        tau[i] = 0.0
    dmp = np.empty(3)
    taxis = np.empty(3); ang3 = np.empty(3); rate3 = np.empty(3); axes3 = np.empty((3, 3))
    for s in range(ka.n_seg):
        jt = ka.seg_jtype[s]
        if jt == 0 or ka.seg_joint[s] < 0:   # free or anchored base: no joint
            continue
        j = ka.seg_joint[s]
        p = ka.seg_parent[s]
        da = ka.seg_dadr[s]
        qa = ka.seg_qadr[s]
        rc = body_rot[s]
        wrel = body_omega[s] - body_omega[p]
        tq = np.zeros(3)
        if jt == 2:
            th = qpos[qa]
            thd = qvel[da]
            kt = ka.joint_table[j, 0]
            if kt >= 0:
                t = -_table_axis_torque(ka, kt, th)
            else:
                t = -spring_torque(ka.joint_spring[j, 0, 0], ka.joint_spring[j, 0, 1],
                                   ka.joint_spring[j, 0, 2], ka.joint_dissipation[j, 0],
                                   ka.joint_stop[j, 0], th, thd)
            t -= ka.joint_viscous[j, 0] * thd
            f = ka.joint_coulomb[j, 0]
            if f > 0.0 and thd != 0.0:
                wf = ka.joint_coulomb_speed[j, 0]
                sat = _coulomb_sat(abs(thd), wf)
                t -= math.copysign(f * sat, thd)
            axis_w = mv3(rc, ka.seg_pin_axis[s])
            tq = t * axis_w
            joint_angle[j, 0] = th; joint_angle[j, 1] = 0.0; joint_angle[j, 2] = 0.0
        elif ka.joint_euler[j] == 1:
            jp = mm3(body_rot[p], ka.seg_jframe_parent[s])
            jc = mm3(rc, ka.seg_jframe_child[s])
            euler_joint_torque(ka, j, jp, jc, wrel, taxis, ang3, rate3, axes3)
            for i in range(3):
                joint_angle[j, i] = ang3[i]
            _euler_locks(ka, s, j, rc, joint_lock, joint_lock_q, commit, taxis, ang3, rate3,
                         axes3, tq)
        else:
            jp = mm3(body_rot[p], ka.seg_jframe_parent[s])
            jc = mm3(rc, ka.seg_jframe_child[s])
            zp = jp[:, 2].copy(); zc = jc[:, 2].copy()
            cth = zp[0] * zc[0] + zp[1] * zc[1] + zp[2] * zc[2]
            cth = max(-1.0, min(1.0, cth))
            th = math.acos(cth)
            qj = mtm3(jp, jc)
            phi = math.atan2(qj[1, 2], qj[0, 2])
            qq = rot_to_quat(qj)
            psi = 2.0 * math.atan2(qq[3], qq[0])
            if psi > math.pi:
                psi -= 2.0 * math.pi
            elif psi < -math.pi:
                psi += 2.0 * math.pi
            joint_angle[j, 0] = th; joint_angle[j, 1] = phi; joint_angle[j, 2] = psi
            nx = zp[1] * zc[2] - zp[2] * zc[1]
            ny = zp[2] * zc[0] - zp[0] * zc[2]
            nz = zp[0] * zc[1] - zp[1] * zc[0]
            sth = math.sqrt(nx * nx + ny * ny + nz * nz)
            g = (zp + zc) / (1.0 + cth) if cth > -0.999999 else zc
            psid = g[0] * wrel[0] + g[1] * wrel[1] + g[2] * wrel[2]
            kf = ka.joint_table[j, 0]
            if sth > 1e-9:
                thd = (nx * wrel[0] + ny * wrel[1] + nz * wrel[2]) / sth
                if kf >= 0:
                    tf = _torque_table(ka, kf, th, phi)
                else:
                    tf = spring_torque(ka.joint_spring[j, 0, 0], ka.joint_spring[j, 0, 1],
                                       ka.joint_spring[j, 0, 2], ka.joint_dissipation[j, 0],
                                       ka.joint_stop[j, 0], th, thd)
                tq[0] -= tf * nx / sth; tq[1] -= tf * ny / sth; tq[2] -= tf * nz / sth
            elif kf < 0:
                # θ -> 0: T(θ) n -> k1 (z_p x z_c) (linear part only); a table
                # gives no direction there (ATB: 0)
                k1 = ka.joint_spring[j, 0, 0]
                tq[0] -= k1 * nx; tq[1] -= k1 * ny; tq[2] -= k1 * nz
            kt = ka.joint_table[j, 1]
            if kt >= 0:
                tt = _table_axis_torque(ka, kt, psi)
            else:
                tt = spring_torque(ka.joint_spring[j, 1, 0], ka.joint_spring[j, 1, 1],
                                   ka.joint_spring[j, 1, 2], ka.joint_dissipation[j, 1],
                                   ka.joint_stop[j, 1], psi, psid)
            for i in range(3):
                tq[i] -= tt * g[i]
            _damping(ka.joint_viscous[j, 0], ka.joint_coulomb[j, 0],
                     ka.joint_coulomb_speed[j, 0], wrel, dmp)
            for i in range(3):
                tq[i] += dmp[i]
        # ---- lock / unlock of pins and balls (ATB UPDATE_JOINTS): while
        # locked, a penalty spring-damper replaces the joint torque
        if ka.joint_lockable[j] == 1 and ka.joint_euler[j] == 0:
            lk = joint_lock[j]
            was = lk & 1
            qrel = rot_to_quat(mtm3(body_rot[p], rc))
            if jt == 2:
                aw = mv3(rc, ka.seg_pin_axis[s])
                wtest = abs(qvel[da])
                tfree = abs(aw[0] * tq[0] + aw[1] * tq[1] + aw[2] * tq[2])
            else:
                aw = np.zeros(3)
                wtest = math.sqrt(wrel[0] ** 2 + wrel[1] ** 2 + wrel[2] ** 2)
                tfree = math.sqrt(tq[0] ** 2 + tq[1] ** 2 + tq[2] ** 2)
            if was == 0:
                t2 = ka.joint_unlock_torque[j, 0]
                t3 = ka.joint_unlock_speed[j, 0]
                if commit and ((t2 > 0.0 and tfree < t2)
                               or (t2 == 0.0 and t3 > 0.0 and wtest < t3)):
                    lk = 1 | 8
                    for i in range(4):
                        joint_lock_q[j, i] = qrel[i]
            elif (lk & 8) == 0:
                lk |= 8
                for i in range(4):
                    joint_lock_q[j, i] = qrel[i]
            if (lk & 1) != 0:
                # rotation vector of the error qlock^-1 * qrel, in child axes
                q0 = joint_lock_q[j]
                ew = q0[0] * qrel[0] + q0[1] * qrel[1] + q0[2] * qrel[2] + q0[3] * qrel[3]
                ex = q0[0] * qrel[1] - q0[1] * qrel[0] - q0[2] * qrel[3] + q0[3] * qrel[2]
                ey = q0[0] * qrel[2] + q0[1] * qrel[3] - q0[2] * qrel[0] - q0[3] * qrel[1]
                ez = q0[0] * qrel[3] - q0[1] * qrel[2] + q0[2] * qrel[1] - q0[3] * qrel[0]
                sgn = 1.0 if ew >= 0 else -1.0
                err = np.array([2.0 * sgn * ex, 2.0 * sgn * ey, 2.0 * sgn * ez])
                err_w = mv3(rc, err)
                if jt == 2:
                    inert = _axis_inertia(ka, s, rc, aw)
                else:
                    # mean moment about the joint centre
                    r = ka.seg_jloc_child[s]
                    inert = (ka.seg_inertia[s, 0, 0] + ka.seg_inertia[s, 1, 1]
                             + ka.seg_inertia[s, 2, 2]
                             + 2.0 * ka.seg_mass[s] * (r[0] * r[0] + r[1] * r[1]
                                                       + r[2] * r[2])) / 3.0
                om = ka.lock_stiffness
                hold = -(om * om * inert) * err_w - (0.4 * om * inert) * wrel
                if jt == 2:
                    hn = abs(aw[0] * hold[0] + aw[1] * hold[1] + aw[2] * hold[2])
                else:
                    hn = math.sqrt(hold[0] ** 2 + hold[1] ** 2 + hold[2] ** 2)
                t1 = ka.joint_lock_torque[j, 0]
                if commit and was == 1 and t1 > 0.0 and hn > t1:
                    lk = 0
                else:
                    tq = hold
            joint_lock[j] = lk
        for i in range(3):
            joint_torque[j, i] = tq[i]
        tl = mtv3(rc, tq)
        if jt == 1:
            for i in range(3):
                tau[da + i] += tl[i]
        else:
            ax = ka.seg_pin_axis[s]
            tau[da] += ax[0] * tl[0] + ax[1] * tl[1] + ax[2] * tl[2]


# ------------------------------------------------------------------------ ABA --
@njit(cache=True, nogil=True)
def _x6(e, r, x):
    """Plücker motion transform (6, 6) into ``x``: to a frame with axes E
    (rows: new axes in old coordinates) and origin r (old coordinates)."""
    sr = skew(r)
    for i in range(6):
        for j in range(6):
            x[i, j] = 0.0
    for i in range(3):
        for j in range(3):
            x[i, j] = e[i, j]
            x[i + 3, j + 3] = e[i, j]
            acc = 0.0
            for k in range(3):
                acc += e[i, k] * sr[k, j]
            x[i + 3, j] = -acc


@njit(cache=True, nogil=True)
def _crm_mul(v, u, out):
    """out = v x_m u (spatial motion cross product)."""
    w0, w1, w2, o0, o1, o2 = v[0], v[1], v[2], v[3], v[4], v[5]
    out[0] = w1 * u[2] - w2 * u[1]
    out[1] = w2 * u[0] - w0 * u[2]
    out[2] = w0 * u[1] - w1 * u[0]
    out[3] = w1 * u[5] - w2 * u[4] + o1 * u[2] - o2 * u[1]
    out[4] = w2 * u[3] - w0 * u[5] + o2 * u[0] - o0 * u[2]
    out[5] = w0 * u[4] - w1 * u[3] + o0 * u[1] - o1 * u[0]


@njit(cache=True, nogil=True)
def _crf_mul(v, f, out):
    """out = v x* f (spatial force cross product)."""
    w0, w1, w2, o0, o1, o2 = v[0], v[1], v[2], v[3], v[4], v[5]
    out[0] = w1 * f[2] - w2 * f[1] + o1 * f[5] - o2 * f[4]
    out[1] = w2 * f[0] - w0 * f[2] + o2 * f[3] - o0 * f[5]
    out[2] = w0 * f[1] - w1 * f[0] + o0 * f[4] - o1 * f[3]
    out[3] = w1 * f[5] - w2 * f[4]
    out[4] = w2 * f[3] - w0 * f[5]
    out[5] = w0 * f[4] - w1 * f[3]


@njit(cache=True, nogil=True)
def _motion_subspace(jt, d, a, sm):
    """Motion subspace S (6, nd) of a joint into ``sm`` (6, 6): type ``jt``,
    joint centre ``d`` and pin axis ``a`` in the child's axes."""
    for i in range(6):
        for j in range(6):
            sm[i, j] = 0.0
    if jt == 0:
        for i in range(6):
            sm[i, i] = 1.0
        return
    if jt == 1:
        sd = skew(d)
        for i in range(3):
            sm[i, i] = 1.0
            for j in range(3):
                sm[i + 3, j] = sd[i, j]
        return
    sm[0, 0] = a[0]; sm[1, 0] = a[1]; sm[2, 0] = a[2]
    sm[3, 0] = d[1] * a[2] - d[2] * a[1]
    sm[4, 0] = d[2] * a[0] - d[0] * a[2]
    sm[5, 0] = d[0] * a[1] - d[1] * a[0]


@njit(cache=True, nogil=True)
def _small_inverse(a, nd, out):
    """Inverse of the symmetric positive definite leading nd x nd block of
    ``a`` (Gauss-Jordan, nd <= 6)."""
    m = np.zeros((6, 12))
    for i in range(nd):
        for j in range(nd):
            m[i, j] = a[i, j]
        m[i, nd + i] = 1.0
    for c in range(nd):
        piv = c
        big = abs(m[c, c])
        for r in range(c + 1, nd):
            if abs(m[r, c]) > big:
                big = abs(m[r, c]); piv = r
        if piv != c:
            for j in range(2 * nd):
                tmp = m[c, j]; m[c, j] = m[piv, j]; m[piv, j] = tmp
        inv = 1.0 / m[c, c]
        for j in range(2 * nd):
            m[c, j] *= inv
        for r in range(nd):
            if r != c:
                fct = m[r, c]
                if fct != 0.0:
                    for j in range(2 * nd):
                        m[r, j] -= fct * m[c, j]
    for i in range(nd):
        for j in range(nd):
            out[i, j] = m[i, nd + j]


@kernel_only
def anchor_acceleration(ka, b, body_rot, body_vel, body_omega, body_acc, body_alpha, out):
    """Spatial acceleration (6,) of a base's parent frame, in its axes, with
    gravity as a base acceleration: the inertial frame for a free base
    (b < 0), else the anchor body ``b`` (a vehicle or the ground, whose
    origin acceleration and angular acceleration are current in body_*):
    (R^T alpha, R^T (a - omega x v - g))."""
    if b < 0:
        for i in range(3):
            out[i] = 0.0
            out[i + 3] = -ka.gravity[i]
        return
    w = body_omega[b]
    v = body_vel[b]
    lin = np.empty(3)
    lin[0] = body_acc[b, 0] - (w[1] * v[2] - w[2] * v[1]) - ka.gravity[0]
    lin[1] = body_acc[b, 1] - (w[2] * v[0] - w[0] * v[2]) - ka.gravity[1]
    lin[2] = body_acc[b, 2] - (w[0] * v[1] - w[1] * v[0]) - ka.gravity[2]
    r = body_rot[b]
    for i in range(3):
        a = 0.0
        ln = 0.0
        for k in range(3):
            a += r[k, i] * body_alpha[b, k]
            ln += r[k, i] * lin[k]
        out[i] = a
        out[i + 3] = ln


@kernel_only
def aba(ka, qpos, qvel, tau, body_pos, body_rot, body_vel, body_omega, body_acc, body_alpha,
        seg_qrel, f_world, m_world, qacc, seg_acc_body):
    """Forward dynamics (Featherstone ABA): ``qacc`` (n_dof,) and each
    segment's spatial acceleration in body axes ``seg_acc_body`` (n_seg, 6)
    with gravity removed (true accelerations), from the state and the
    applied forces ``f_world``/``m_world`` (inertial axes, about the CG).
    ``body_acc``/``body_alpha`` are read for the anchor bodies of anchored
    bases only."""
    n = ka.n_seg
    ia = np.zeros((n, 6, 6))
    pa = np.zeros((n, 6))
    cc = np.zeros((n, 6))
    vb = np.zeros((n, 6))
    xs = np.zeros((n, 6, 6))
    ss = np.zeros((n, 6, 6))
    us = np.zeros((n, 6, 6))
    dinv = np.zeros((n, 6, 6))
    uu = np.zeros((n, 6))
    vj = np.zeros(6)
    tmp6 = np.zeros(6)
    iaa = np.zeros((6, 6))
    t66 = np.zeros((6, 6))
    dd = np.zeros((6, 6))
    paa = np.zeros(6)
    for s in range(n):
        r = body_rot[s]
        for i in range(3):
            w = 0.0; v = 0.0
            for k in range(3):
                w += r[k, i] * body_omega[s, k]
                v += r[k, i] * body_vel[s, k]
            vb[s, i] = w; vb[s, i + 3] = v
        _motion_subspace(ka.seg_jtype[s], ka.seg_jloc_child[s], ka.seg_pin_axis[s], ss[s])
        nd = ka.seg_ndof[s]
        da = ka.seg_dadr[s]
        for i in range(6):
            acc = 0.0
            for j in range(nd):
                acc += ss[s, i, j] * qvel[da + j]
            vj[i] = acc
        if ka.seg_jtype[s] != 0:
            _crm_mul(vb[s], vj, cc[s])
            q = seg_qrel[s]
            rr = np.empty(3)
            for i in range(3):
                rr[i] = ka.seg_jloc_parent[s, i]
                for k in range(3):
                    rr[i] -= q[i, k] * ka.seg_jloc_child[s, k]
            _x6(q.T, rr, xs[s])
        else:
            _x6(r.T, body_pos[s], xs[s])
        m = ka.seg_mass[s]
        for i in range(3):
            for j in range(3):
                ia[s, i, j] = ka.seg_inertia[s, i, j]
            ia[s, i + 3, i + 3] = m
        for i in range(6):
            acc = 0.0
            for j in range(6):
                acc += ia[s, i, j] * vb[s, j]
            tmp6[i] = acc
        _crf_mul(vb[s], tmp6, pa[s])
        for i in range(3):
            fl = 0.0; ml = 0.0
            for k in range(3):
                fl += r[k, i] * f_world[s, k]
                ml += r[k, i] * m_world[s, k]
            pa[s, i] -= ml
            pa[s, i + 3] -= fl
    for s in range(n - 1, -1, -1):
        nd = ka.seg_ndof[s]
        da = ka.seg_dadr[s]
        sm = ss[s]
        u_ = us[s]
        for i in range(6):
            for j in range(nd):
                acc = 0.0
                for k in range(6):
                    acc += ia[s, i, k] * sm[k, j]
                u_[i, j] = acc
        for i in range(nd):
            for j in range(nd):
                acc = 0.0
                for k in range(6):
                    acc += sm[k, i] * u_[k, j]
                dd[i, j] = acc
        _small_inverse(dd, nd, dinv[s])
        for i in range(nd):
            acc = tau[da + i]
            for k in range(6):
                acc -= sm[k, i] * pa[s, k]
            uu[s, i] = acc
        p = ka.seg_parent[s]
        if p < 0:
            continue
        di = dinv[s]
        # UD = U Dinv (6, nd) in t66
        for i in range(6):
            for j in range(nd):
                acc = 0.0
                for k in range(nd):
                    acc += u_[i, k] * di[k, j]
                t66[i, j] = acc
        for i in range(6):
            for j in range(6):
                acc = 0.0
                for k in range(nd):
                    acc += t66[i, k] * u_[j, k]
                iaa[i, j] = ia[s, i, j] - acc
        for i in range(6):
            acc = pa[s, i]
            for k in range(6):
                acc += iaa[i, k] * cc[s, k]
            for k in range(nd):
                acc += t66[i, k] * uu[s, k]
            paa[i] = acc
        x = xs[s]
        # ia[p] += X^T iaa X ; pa[p] += X^T paa
        for i in range(6):
            for j in range(6):
                acc = 0.0
                for k in range(6):
                    acc += iaa[i, k] * x[k, j]
                t66[i, j] = acc
        for i in range(6):
            for j in range(6):
                acc = 0.0
                for k in range(6):
                    acc += x[k, i] * t66[k, j]
                ia[p, i, j] += acc
            acc = 0.0
            for k in range(6):
                acc += x[k, i] * paa[k]
            pa[p, i] += acc
    ag = np.zeros(6)
    acc6 = np.zeros((n, 6))
    a1 = np.zeros(6)
    qdd = np.zeros(6)
    for s in range(n):
        p = ka.seg_parent[s]
        nd = ka.seg_ndof[s]
        da = ka.seg_dadr[s]
        x = xs[s]
        if p < 0:
            anchor_acceleration(ka, ka.seg_anchor[s], body_rot, body_vel, body_omega,
                                body_acc, body_alpha, ag)
        for i in range(6):
            acc = cc[s, i]
            for k in range(6):
                acc += x[i, k] * (acc6[p, k] if p >= 0 else ag[k])
            a1[i] = acc
        for i in range(nd):
            acc = uu[s, i]
            for k in range(6):
                acc -= us[s, k, i] * a1[k]
            tmp6[i] = acc
        for i in range(nd):
            acc = 0.0
            for k in range(nd):
                acc += dinv[s, i, k] * tmp6[k]
            qdd[i] = acc
            qacc[da + i] = acc
        for i in range(6):
            acc = a1[i]
            for k in range(nd):
                acc += ss[s, i, k] * qdd[k]
            acc6[s, i] = acc
    for s in range(n):
        for i in range(3):
            gl = 0.0
            for k in range(3):
                gl += body_rot[s, k, i] * ka.gravity[k]
            seg_acc_body[s, i] = acc6[s, i]
            seg_acc_body[s, i + 3] = acc6[s, i + 3] + gl


# ------------------------------------------------------------------- vehicle --
@kernel_only
def _vehicle_motion(ka, t, body_pos, body_rot, body_vel, body_omega, body_acc, body_alpha):
    """Prescribed vehicle motion from the C.3 pulse: acceleration along the
    vehicle x axis of -pulse(t) (a positive value decelerates +x motion),
    piecewise linear in time from t0 every dt, zero outside the table;
    velocity and position are its exact integrals.  No rotation."""
    for v in range(ka.n_veh):
        b = ka.n_seg + v
        ax = ka.veh_rot[v, :, 0]
        adr = ka.veh_pulse_adr[v]
        num = ka.veh_pulse_num[v]
        t0 = ka.veh_pulse_t0[v]
        dt = ka.veh_pulse_dt[v]
        acc = 0.0
        dv = 0.0   # ∫ pulse
        dx = 0.0   # ∫∫ pulse
        if num > 0 and dt > 0.0 and t > t0:
            tau = t - t0
            for k in range(num - 1):
                a0 = ka.veh_pulse_accel[adr + k]
                a1 = ka.veh_pulse_accel[adr + k + 1]
                h = dt if tau > dt else tau
                if h <= 0.0:
                    break
                slope = (a1 - a0) / dt
                dx += dv * h + 0.5 * a0 * h * h + slope * h * h * h / 6.0
                dv += a0 * h + 0.5 * slope * h * h
                if tau <= dt:
                    acc = a0 + slope * h
                tau -= dt
            if tau > 0.0:
                dx += dv * tau
        v0 = ka.veh_v0[v]
        for i in range(3):
            body_pos[b, i] = ka.veh_origin[v, i] + ax[i] * (v0 * t - dx)
            body_vel[b, i] = ax[i] * (v0 - dv)
            body_acc[b, i] = -ax[i] * acc
            body_omega[b, i] = 0.0
            body_alpha[b, i] = 0.0
            for j in range(3):
                body_rot[b, i, j] = ka.veh_rot[v, i, j]
    g = ka.n_body - 1
    for i in range(3):
        body_pos[g, i] = 0.0; body_vel[g, i] = 0.0; body_omega[g, i] = 0.0
        body_acc[g, i] = 0.0; body_alpha[g, i] = 0.0
        for j in range(3):
            body_rot[g, i, j] = 1.0 if i == j else 0.0


# ------------------------------------------------------------------- forward --
# a constant True/False typed as a plain bool (refs.unliteral: a literal
# would make numba compile a separate copy of the callee's call tree per value)
_flag = unliteral


@njit(cache=True, nogil=True, inline="always")      # no library of its own: see _state_entry
def _forward(ka, st, commit):
    """All forces and accelerations at the current state (the kinematics in
    ``st.body_*`` must be current).  ``commit`` updates the contact, belt,
    slip and lock histories."""
    f = st.f_total
    m = st.m_total
    for b in range(ka.n_body):
        for i in range(3):
            f[b, i] = 0.0
            m[b, i] = 0.0
    for s in range(ka.n_seg):
        for i in range(3):
            f[s, i] = st.f_ext[s, i]
            m[s, i] = st.m_ext[s, i]
    _plane_contacts(ka, st.body_pos, st.body_rot, st.body_vel, st.body_omega, st.pc_dmax,
                   st.pc_wmax, commit, f, m, st.pc_defl, st.pc_force, st.pc_point)
    _segment_contacts(ka, st.body_pos, st.body_rot, st.body_vel, st.body_omega, st.sc_dmax,
                     st.sc_wmax, st.sc_normal, commit, f, m, st.sc_defl, st.sc_force,
                     st.sc_point)
    _belt_forces(ka, st.body_pos, st.body_rot, st.bp_local, st.bp_active, st.sec_L0, st.sec_emax,
                st.sec_wmax, commit, f, m, st.sec_length, st.sec_T, st.bp_force)
    joint_forces(ka, st.qpos, st.qvel, st.body_rot, st.body_omega, st.joint_lock,
                 st.joint_lock_q, commit, st.tau, st.joint_angle, st.joint_torque)
    aba(ka, st.qpos, st.qvel, st.tau, st.body_pos, st.body_rot, st.body_vel, st.body_omega,
        st.body_acc, st.body_alpha, st.seg_qrel, f, m, st.qacc, st.seg_acc_body)
    for s in range(ka.n_seg):
        r = st.body_rot[s]
        ab = st.seg_acc_body[s]
        w = mtv3(r, st.body_omega[s])
        v = mtv3(r, st.body_vel[s])
        lin = np.empty(3)
        lin[0] = ab[3] + w[1] * v[2] - w[2] * v[1]
        lin[1] = ab[4] + w[2] * v[0] - w[0] * v[2]
        lin[2] = ab[5] + w[0] * v[1] - w[1] * v[0]
        acc = mv3(r, lin)
        alpha = mv3(r, ab[0:3])
        for i in range(3):
            st.body_acc[s, i] = acc[i]
            st.body_alpha[s, i] = alpha[i]


# ------------------------------------------------------------------- impulse --
@kernel_only
def impulse_at(ka, st, sa, sb, pt, d, nrm, crest):
    """ATB's impulse at first contact (IMPULS) for one contact: body ``sa``
    (a segment) and body ``sb`` (any body) touch at ``pt`` with normal
    ``nrm`` (towards ``sa``); the contact force on ``sa`` points along the
    unit vector ``d`` (on ``sb`` along -d).  With u = H^-1 J_d^T the joint
    response to a unit force pair along d (two ABA calls with and without
    it: the difference removes gravity, velocity-product terms and all other
    loads) and v_n the normal relative velocity of the two contact points,
    the rates jump by alpha*u with alpha = -2 crest v_n / (n . J u), so
    v_n -> (1 - 2 crest) v_n: e = 2 crest - 1.  Applied only while the
    points approach (v_n < 0; ATB's formula would also pull separating
    bodies together).  ``st`` kinematics are refreshed.  Returns alpha
    (N s), 0 when nothing was applied."""
    n = ka.n_body
    va = np.empty(3); vb = np.empty(3); f = np.empty(3)
    _point_velocity(sa, pt, st.body_pos, st.body_vel, st.body_omega, va)
    _point_velocity(sb, pt, st.body_pos, st.body_vel, st.body_omega, vb)
    vn0 = 0.0
    for i in range(3):
        vn0 += (va[i] - vb[i]) * nrm[i]
    if not vn0 < 0.0:
        return 0.0
    tau0 = np.zeros(ka.n_dof)
    f0 = np.zeros((n, 3)); m0 = np.zeros((n, 3))
    f1 = np.zeros((n, 3)); m1 = np.zeros((n, 3))
    for i in range(3):
        f[i] = d[i]
    _apply(sa, pt, f, st.body_pos, f1, m1)
    for i in range(3):
        f[i] = -d[i]
    _apply(sb, pt, f, st.body_pos, f1, m1)
    qa0 = np.zeros(ka.n_dof); qa1 = np.zeros(ka.n_dof)
    sab = np.zeros((ka.n_seg, 6))
    aba(ka, st.qpos, st.qvel, tau0, st.body_pos, st.body_rot, st.body_vel, st.body_omega,
        st.body_acc, st.body_alpha, st.seg_qrel, f0, m0, qa0, sab)
    aba(ka, st.qpos, st.qvel, tau0, st.body_pos, st.body_rot, st.body_vel, st.body_omega,
        st.body_acc, st.body_alpha, st.seg_qrel, f1, m1, qa1, sab)
    u = qa1 - qa0
    # n . J u: the normal relative velocity the rates u give (kinematics
    # is affine in the rates; the anchors' part cancels in the difference)
    bp = st.body_pos.copy(); br = st.body_rot.copy(); bv = st.body_vel.copy()
    bw = st.body_omega.copy(); bq = st.seg_qrel.copy()
    q1 = st.qvel + u
    _kinematics(ka, st.qpos, q1, bp, br, bv, bw, bq)
    _point_velocity(sa, pt, bp, bv, bw, va)
    _point_velocity(sb, pt, bp, bv, bw, vb)
    vn1 = 0.0
    for i in range(3):
        vn1 += (va[i] - vb[i]) * nrm[i]
    tdv = vn1 - vn0
    if not tdv > 0.0:
        return 0.0
    alpha = -2.0 * crest * vn0 / tdv
    for i in range(ka.n_dof):
        st.qvel[i] += alpha * u[i]
    _kinematics(ka, st.qpos, st.qvel, st.body_pos, st.body_rot, st.body_vel,
               st.body_omega, st.seg_qrel)
    return alpha


@njit(cache=True, nogil=True)
def _impulse_direction(fv, nrm, d):
    fm = math.sqrt(fv[0] * fv[0] + fv[1] * fv[1] + fv[2] * fv[2])
    for i in range(3):
        d[i] = fv[i] / fm if fm > 0.0 else nrm[i]


@kernel_only
def _engagement_crest(ka, defl, engaged, k, kf, t0):
    """Update contact ``k``'s engaged flag from its deflection; CREST (D3
    of its friction function ``kf``) if it engages now and an impulse
    applies, else 0."""
    now = 1 if defl > 0.0 else 0
    first = now == 1 and engaged[k] == 0
    engaged[k] = now
    if not first or t0 or ka.contact_impulse == 0 or kf < 0:
        return 0.0
    return ka.func_d[kf, 3]


@kernel_only
def _contact_impulses(ka, st):
    """After a committed :func:`forward` at the start of a step: ATB's
    UPDATE -> IMPULS.  A plane or segment contact whose deflection is > 0 now
    and was not at the last committed evaluation (ATB: D > DG0 >= DLAST,
    DG0 = 0 here) gets :func:`impulse_at` with CREST = D3 of its friction
    function (ATB's TAB(NF+3); none when 0 or when there is no friction
    function), in contact order (planes, then segment pairs), each on the
    rates left by the previous one.  None at t = 0 (ATB skips TIME = 0).
    The impulse acts along the contact force (normal plus friction), as in
    ATB.  Updates ``pc_engaged``/``sc_engaged``; returns the number of
    impulses applied."""
    count = 0
    t0 = st.time[0] <= 0.0
    d = np.empty(3); nrm = np.empty(3); pt = np.empty(3)
    for k in range(ka.pc_plane.shape[0]):
        crest = _engagement_crest(ka, st.pc_defl[k], st.pc_engaged, k, ka.pc_func[k, 4], t0)
        if crest == 0.0:
            continue
        b = ka.pc_body[k]; pl = ka.pc_plane[k]
        for i in range(3):
            acc = 0.0
            for j in range(3):
                acc += st.body_rot[b, i, j] * ka.plane_normal[pl, j]
            nrm[i] = acc
            pt[i] = st.pc_point[k, i]
        _impulse_direction(st.pc_force[k], nrm, d)
        if impulse_at(ka, st, ka.pc_seg[k], b, pt, d, nrm, crest) != 0.0:
            count += 1
    for k in range(ka.sc_body_a.shape[0]):
        crest = _engagement_crest(ka, st.sc_defl[k], st.sc_engaged, k, ka.sc_func[k, 4], t0)
        if crest == 0.0:
            continue
        for i in range(3):
            nrm[i] = st.sc_normal[k, i]
            pt[i] = st.sc_point[k, i]
        _impulse_direction(st.sc_force[k], nrm, d)
        if impulse_at(ka, st, ka.sc_body_b[k], ka.sc_body_a[k], pt, d, nrm, crest) != 0.0:
            count += 1
    return count


@kernel_only
def integrate_positions(ka, qpos, qvel, body_rot, dt):
    for s in range(ka.n_seg):
        jt = ka.seg_jtype[s]
        qa = ka.seg_qadr[s]
        da = ka.seg_dadr[s]
        if jt == 0:
            v = mv3(body_rot[s], qvel[da + 3:da + 6])
            for i in range(3):
                qpos[qa + i] += dt * v[i]
            qn = quat_integrate(qpos[qa + 3:qa + 7], qvel[da:da + 3], dt)
            for i in range(4):
                qpos[qa + 3 + i] = qn[i]
        elif jt == 1:
            qn = quat_integrate(qpos[qa:qa + 4], qvel[da:da + 3], dt)
            for i in range(4):
                qpos[qa + i] = qn[i]
        else:
            qpos[qa] += dt * qvel[da]


@njit(cache=True, nogil=True, inline="always")      # no library of its own: see _state_entry
def _step_euler(ka, st, dt, prescribed_vehicle):
    """One semi-implicit (symplectic) Euler step: forces and accelerations at
    t_n (histories committed; then ATB's impulse at first contact,
    :func:`contact_impulses`, and the accelerations again at the new rates),
    v_{n+1} = v_n + dt a_n, q_{n+1} from v_{n+1}.
    With ``prescribed_vehicle`` the C-card motion is evaluated; otherwise
    the vehicle poses/velocities in ``st.body_*`` are left as the caller
    (a coupled FE code) set them."""
    if prescribed_vehicle:
        _vehicle_motion(ka, st.time[0], st.body_pos, st.body_rot, st.body_vel,
                       st.body_omega, st.body_acc, st.body_alpha)
    _kinematics(ka, st.qpos, st.qvel, st.body_pos, st.body_rot, st.body_vel,
               st.body_omega, st.seg_qrel)
    _forward(ka, st, _flag(True))
    if _contact_impulses(ka, st) > 0:
        _forward(ka, st, _flag(False))       # accelerations at the new rates
    for i in range(ka.n_dof):
        st.qvel[i] += dt * st.qacc[i]
    integrate_positions(ka, st.qpos, st.qvel, st.body_rot, dt)
    st.time[0] += dt


@njit(cache=True, nogil=True)
def _copy_state(src_q, src_v, dst_q, dst_v):
    for i in range(src_q.shape[0]):
        dst_q[i] = src_q[i]
    for i in range(src_v.shape[0]):
        dst_v[i] = src_v[i]


@kernel_only
def step_rk4(ka, st, dt, prescribed_vehicle):
    """Classical RK4 on (q, v) with the histories frozen over the step and
    committed at the start state (for smooth problems and peer checks)."""
    q0 = st.qpos.copy()
    v0 = st.qvel.copy()
    t0 = st.time[0]
    kv = np.zeros((4, ka.n_dof))   # dv/dt
    kq = np.zeros((4, ka.n_dof))   # velocities used for q
    for stage in range(4):
        if stage == 0:
            h = 0.0
        elif stage == 3:
            h = dt
        else:
            h = 0.5 * dt
        if stage > 0:
            _copy_state(q0, v0, st.qpos, st.qvel)
            for i in range(ka.n_dof):
                st.qvel[i] = v0[i] + h * kv[stage - 1, i]
            # q(t0 + h) along the previous stage's velocity
            _kinematics(ka, st.qpos, st.qvel, st.body_pos, st.body_rot, st.body_vel,
                       st.body_omega, st.seg_qrel)
            vq = kq[stage - 1].copy()
            integrate_positions(ka, st.qpos, vq, st.body_rot, h)
        st.time[0] = t0 + h
        if prescribed_vehicle:
            _vehicle_motion(ka, st.time[0], st.body_pos, st.body_rot, st.body_vel,
                           st.body_omega, st.body_acc, st.body_alpha)
        _kinematics(ka, st.qpos, st.qvel, st.body_pos, st.body_rot, st.body_vel,
                   st.body_omega, st.seg_qrel)
        _forward(ka, st, stage == 0)
        if stage == 0 and _contact_impulses(ka, st) > 0:
            _forward(ka, st, _flag(False))
            for i in range(ka.n_dof):
                v0[i] = st.qvel[i]
        for i in range(ka.n_dof):
            kv[stage, i] = st.qacc[i]
            kq[stage, i] = st.qvel[i]
    _copy_state(q0, v0, st.qpos, st.qvel)
    _kinematics(ka, st.qpos, st.qvel, st.body_pos, st.body_rot, st.body_vel,
               st.body_omega, st.seg_qrel)
    vavg = (kq[0] + 2.0 * kq[1] + 2.0 * kq[2] + kq[3]) / 6.0
    for i in range(ka.n_dof):
        st.qvel[i] = v0[i] + dt * (kv[0, i] + 2.0 * kv[1, i] + 2.0 * kv[2, i] + kv[3, i]) / 6.0
    integrate_positions(ka, st.qpos, vavg, st.body_rot, dt)
    st.time[0] = t0 + dt


# ------------------------------------------------------ Python entry points --
# Compiled entries (with a CPython wrapper) take ``ka`` / ``st`` as struct
# references (refs.py); the public names below convert the named tuples and
# call them.  numba links a callee's whole code into every caller's library
# and optimises and generates it again there, so each entry costs a compile
# of its whole call tree: the state kernels share ONE entry (an op code picks
# the work; the RK4 integrator, which only occupant-only runs may ask for,
# has its own), and the kernel layers under it are kept few: the loops of
# ``advance`` are written out here, and _step_euler and _forward (small
# bodies calling the big kernels) are inlined (numba IR), each from one call
# site here, instead of being libraries that compile the whole tree again.
OP_ADVANCE, OP_STEP, OP_FORWARD, OP_UPDATE_KINEMATICS, OP_IMPULSES, OP_BELTS = range(6)


@njit(cache=True, nogil=True)
def _state_entry(ka, st, op, dt, n_steps, flag):
    """The state kernels' entry.  ``op``: OP_ADVANCE: ``n_steps`` Euler
    steps (``flag`` = prescribed vehicle), then the kinematics and forces at
    the final time (not committed), returning -1 or the index of the step
    after which the joint rates or accelerations stopped being finite (the
    state is left as it was then, for ``state.check_state`` to diagnose);
    OP_STEP: ``n_steps`` :func:`_step_euler` alone (same return); OP_FORWARD: :func:`_forward` with
    ``commit = flag``; OP_UPDATE_KINEMATICS: vehicle motion and kinematics;
    OP_IMPULSES: :func:`_contact_impulses`, returning their number;
    OP_BELTS: the belt forces alone into ``st.f_total``/``st.m_total``
    (zeroed first), ``flag`` = commit."""
    if op == OP_ADVANCE or op == OP_STEP:
        for k in range(n_steps):
            _step_euler(ka, st, dt, flag)
            for i in range(ka.n_dof):
                if not (math.isfinite(st.qvel[i]) and math.isfinite(st.qacc[i])):
                    return k
        if op == OP_STEP:
            return -1
        if flag:
            _vehicle_motion(ka, st.time[0], st.body_pos, st.body_rot, st.body_vel,
                            st.body_omega, st.body_acc, st.body_alpha)
        _kinematics(ka, st.qpos, st.qvel, st.body_pos, st.body_rot, st.body_vel,
                    st.body_omega, st.seg_qrel)
    if op == OP_ADVANCE or op == OP_FORWARD:
        _forward(ka, st, flag and op == OP_FORWARD)
    if op == OP_UPDATE_KINEMATICS:
        _vehicle_motion(ka, st.time[0], st.body_pos, st.body_rot, st.body_vel, st.body_omega,
                        st.body_acc, st.body_alpha)
        _kinematics(ka, st.qpos, st.qvel, st.body_pos, st.body_rot, st.body_vel,
                    st.body_omega, st.seg_qrel)
    elif op == OP_IMPULSES:
        return _contact_impulses(ka, st)
    elif op == OP_BELTS:
        st.f_total[:] = 0.0
        st.m_total[:] = 0.0
        _belt_forces(ka, st.body_pos, st.body_rot, st.bp_local, st.bp_active, st.sec_L0,
                     st.sec_emax, st.sec_wmax, flag, st.f_total, st.m_total, st.sec_length,
                     st.sec_T, st.bp_force)
    return -1


@njit(cache=True, nogil=True)
def _advance_rk4(ka, st, dt, n_steps, prescribed_vehicle):
    """OP_ADVANCE of :func:`_state_entry` with :func:`step_rk4` steps."""
    for k in range(n_steps):
        step_rk4(ka, st, dt, prescribed_vehicle)
        for i in range(ka.n_dof):
            if not (math.isfinite(st.qvel[i]) and math.isfinite(st.qacc[i])):
                return k
    if prescribed_vehicle:
        _vehicle_motion(ka, st.time[0], st.body_pos, st.body_rot, st.body_vel,
                        st.body_omega, st.body_acc, st.body_alpha)
    _kinematics(ka, st.qpos, st.qvel, st.body_pos, st.body_rot, st.body_vel,
                st.body_omega, st.seg_qrel)
    _forward(ka, st, _flag(False))
    return -1


def advance(ka, st, dt, n_steps, method, prescribed_vehicle):
    """``n_steps`` steps of ``dt`` (method 0 = semi-implicit Euler, 1 = RK4),
    then the kinematics and forces at the final time (not committed).

    Returns -1, or the index of the step after which the joint rates or
    accelerations stopped being finite (the state is left as it was then,
    for :func:`bajadyn.occupant.state.check_state` to diagnose)."""
    if method == 1:
        return _advance_rk4(as_ref(ka), as_ref(st), float(dt), int(n_steps),
                            bool(prescribed_vehicle))
    return _state_entry(as_ref(ka), as_ref(st), OP_ADVANCE, float(dt), int(n_steps),
                        bool(prescribed_vehicle))


def step_euler(ka, st, dt, prescribed_vehicle):
    _state_entry(as_ref(ka), as_ref(st), OP_STEP, float(dt), 1, bool(prescribed_vehicle))


def forward(ka, st, commit):
    _state_entry(as_ref(ka), as_ref(st), OP_FORWARD, 0.0, 0, bool(commit))


def update_kinematics(ka, st):
    _state_entry(as_ref(ka), as_ref(st), OP_UPDATE_KINEMATICS, 0.0, 0, False)


def contact_impulses(ka, st):
    return _state_entry(as_ref(ka), as_ref(st), OP_IMPULSES, 0.0, 0, False)


def belt_forces_on_state(ka, st, commit=False):
    """The belt forces alone at ``st`` (harness.belt_forces with the state's
    arrays; ``st.f_total``/``st.m_total`` get the belts' loads only)."""
    _state_entry(as_ref(ka), as_ref(st), OP_BELTS, 0.0, 0, bool(commit))


for _f, _impl in ((step_euler, _step_euler), (forward, _forward),
                  (contact_impulses, _contact_impulses)):
    _f.__doc__ = getattr(_impl, "py_func", _impl).__doc__
update_kinematics.__doc__ = "Vehicle motion (C cards) at ``st.time`` and the kinematics."
for _f in (advance, step_euler, forward, update_kinematics, contact_impulses,
           belt_forces_on_state):
    _f.kernel = _state_entry          # for jit_cache.is_cached


@njit(cache=True, nogil=True)
def _kinematics_entry(ka, qpos, qvel, body_pos, body_rot, body_vel, body_omega, seg_qrel):
    _kinematics(ka, qpos, qvel, body_pos, body_rot, body_vel, body_omega, seg_qrel)


@njit(cache=True, nogil=True)
def _vehicle_motion_entry(ka, t, body_pos, body_rot, body_vel, body_omega, body_acc, body_alpha):
    _vehicle_motion(ka, t, body_pos, body_rot, body_vel, body_omega, body_acc, body_alpha)


kinematics = entry(_kinematics_entry, 1, _kinematics)
vehicle_motion = entry(_vehicle_motion_entry, 1, _vehicle_motion)
torque_table = entry(_torque_table_entry, 1, _torque_table)
table_axis_torque = entry(_table_axis_torque_entry, 1, _table_axis_torque)
