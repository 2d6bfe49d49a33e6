"""Small compiled pieces of the coupled exchange that run every cycle (issue
16 goal 1: no per-cycle NumPy temporaries between the structure and the
occupant): the nodal loads of the mount and of the FE contacts gathered
into the structure's extra-load array, the vehicle's kinematics from the
mount's fit, the occupant's energy accounting (its step's loads and
velocities kept, their work), the accelerometers' local readings, the
occupant state's quick health check (the full diagnosis stays
`occupant.state.check_state`), and the sub-cycled block's pieces (the
vehicle velocity's low-pass, the segments' extrapolated poses, the block's
mean contact load).  The kernels write into arrays they are given: in the
loop a returned array costs ~1 us to box, a NumPy call on small arrays 1-3
us, and a LAPACK call ~15 us with the caches cold after the structure step."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..explicit.kernels import JIT, rot_update
from .mount import _distribute, _fit

__all__ = ["gather_loads", "occupant_state_ok", "momentum", "vehicle_kinematics",
           "keep_velocities", "keep_loads", "low_pass_vehicle", "occupant_work",
           "local_acceleration", "vehicle_load", "mount_loads",
           "after_occupant_step", "extrapolate_poses", "accumulate_block", "block_mean_load"]


@njit(**JIT)
def gather_loads(f_extra, mount_idx, f_mount, slave_node, f_slave):
    """f_extra (n_node, 3) = the mount's nodal forces ``f_mount`` at
    ``mount_idx`` + the contact forces ``f_slave`` at ``slave_node``
    (repeated nodes add up).  Only those rows are cleared: f_extra holds
    these loads alone (zero elsewhere), and clearing all of it cost more
    than the gather (the thesis sled: 61 of 1783 nodes)."""
    for i in range(mount_idx.shape[0]):
        for d in range(3):
            f_extra[mount_idx[i], d] = 0.0
    for i in range(slave_node.shape[0]):
        for d in range(3):
            f_extra[slave_node[i], d] = 0.0
    for i in range(mount_idx.shape[0]):
        for d in range(3):
            f_extra[mount_idx[i], d] += f_mount[i, d]
    for i in range(slave_node.shape[0]):
        for d in range(3):
            f_extra[slave_node[i], d] += f_slave[i, d]


@njit(cache=True, nogil=True)
def occupant_state_ok(qpos, qvel, qacc, body_acc, n_seg, max_accel):
    """True when q, q-dot, q-ddot are finite and no segment's CG acceleration
    exceeds ``max_accel`` [m/s^2] (the conditions `check_state` and the
    coupled run raise on)."""
    for a in (qpos, qvel, qacc):
        for i in range(a.shape[0]):
            if not math.isfinite(a[i]):
                return False
    a2 = max_accel * max_accel
    for s in range(n_seg):
        b = body_acc[s, 0] ** 2 + body_acc[s, 1] ** 2 + body_acc[s, 2] ** 2
        if not b <= a2:
            return False
    return True


def momentum(free_mass, v, rb_mass, rb_v, seg_mass, seg_vel):
    """(3,) N s: sum m v of the free nodes (``free_mass`` 0 on rigid-body
    members), the rigid bodies and the segments."""
    p = free_mass @ v
    if len(rb_mass):
        p = p + rb_mass @ rb_v
    return p + seg_mass @ seg_vel


@njit(**JIT)
def vehicle_kinematics(x, v, idx, p0, o_rel, rot0, t_s, t, samples, n_samples, b, body_pos,
                       body_rot, body_vel, body_omega, body_acc, body_alpha, c_out, q_out, o_out):
    """The vehicle body (row ``b`` of the occupant's body arrays) at t from
    the mount's fit (`mount._fit` of the nodes ``idx``) to x^n and the
    velocities ``v`` at ``t_s``: the pose from x^n; velocity and angular
    velocity extrapolated to t from the fits of the last two velocity
    samples, acceleration their difference quotient (zero with one sample).
    ``samples`` (2, 7): rows (t, v_origin, omega) of the last ``n_samples``
    fits, this one appended.  The fit's centroid, node offsets and vehicle
    origin go into ``c_out`` (3,), ``q_out`` (n, 3), ``o_out`` (3,) (no
    arrays returned: boxing one costs ~1 us).  Returns n_samples."""
    c, r, o, q, vc, w, vo, axes = _fit(x, v, idx, p0, o_rel, rot0)
    if n_samples == 2:
        for k in range(7):
            samples[0, k] = samples[1, k]
        n_samples = 1
    samples[n_samples, 0] = t_s
    for d in range(3):
        samples[n_samples, 1 + d] = vo[d]
        samples[n_samples, 4 + d] = w[d]
    n_samples += 1
    acc = np.zeros(3)
    alpha = np.zeros(3)
    if n_samples == 2:
        ta = samples[0, 0]
        tb = samples[1, 0]
        h = tb - ta
        for d in range(3):
            acc[d] = (samples[1, 1 + d] - samples[0, 1 + d]) / h
            alpha[d] = (samples[1, 4 + d] - samples[0, 4 + d]) / h
        for d in range(3):
            vo[d] = samples[1, 1 + d] + (t - tb) * acc[d]
            w[d] = samples[1, 4 + d] + (t - tb) * alpha[d]
    for d in range(3):
        body_pos[b, d] = o[d]
        body_vel[b, d] = vo[d]
        body_omega[b, d] = w[d]
        body_acc[b, d] = acc[d]
        body_alpha[b, d] = alpha[d]
        for e in range(3):
            body_rot[b, d, e] = axes[d, e]
    for d in range(3):
        c_out[d] = c[d]
        o_out[d] = o[d]
    for i in range(q.shape[0]):
        for d in range(3):
            q_out[i, d] = q[i, d]
    return n_samples


@njit(**JIT)
def low_pass_vehicle(state, body_vel, body_omega, b, a):
    """One step of the sub-cycled vehicle velocity's first-order low-pass:
    ``state`` (2, 3) = a state + (1 - a) (v, omega) of body row ``b``, which
    gets the filtered values (`CoupledRun._filter_vehicle_velocity`)."""
    for d in range(3):
        state[0, d] = a * state[0, d] + (1.0 - a) * body_vel[b, d]
        state[1, d] = a * state[1, d] + (1.0 - a) * body_omega[b, d]
        body_vel[b, d] = state[0, d]
        body_omega[b, d] = state[1, d]


@njit(cache=True, nogil=True)
def keep_velocities(n, body_vel, body_omega, qvel, v0, w0, qv0):
    """v0, w0 (n, 3) = the first n segments' velocities, qv0 = qvel: the
    occupant's state before its step (for `occupant_work`)."""
    for i in range(n):
        for d in range(3):
            v0[i, d] = body_vel[i, d]
            w0[i, d] = body_omega[i, d]
    for j in range(qvel.shape[0]):
        qv0[j] = qvel[j]


@njit(cache=True, nogil=True)
def keep_loads(n, f_total, m_total, f_ext, m_ext, tau, f, m, fx, mx, tau0):
    """The loads of the occupant's step just taken (first n segments): total
    and external forces and moments, generalised joint forces."""
    for i in range(n):
        for d in range(3):
            f[i, d] = f_total[i, d]
            m[i, d] = m_total[i, d]
            fx[i, d] = f_ext[i, d]
            mx[i, d] = m_ext[i, d]
    for j in range(tau.shape[0]):
        tau0[j] = tau[j]


@njit(cache=True, nogil=True)
def occupant_work(n, h, f, m, fx, mx, tau0, v0, w0, qv0, body_vel, body_omega, qvel, keep=False):
    """Work [J] over the occupant's last step of length h (the kept loads
    and velocities, `keep_loads` / `keep_velocities`, and the velocities now)
    with the step's mean velocities (v^n + v^{n+1}) / 2: (applied forces and
    moments, the external (FE contact) share of them, joint forces).  With
    ``keep``, then v0, w0, qv0 = the velocities now (`keep_velocities`: the
    start of the next step)."""
    sf = 0.0
    sm = 0.0
    sfx = 0.0
    smx = 0.0
    for i in range(n):
        for d in range(3):
            vm = 0.5 * (v0[i, d] + body_vel[i, d])
            wm = 0.5 * (w0[i, d] + body_omega[i, d])
            sf += f[i, d] * vm
            sm += m[i, d] * wm
            sfx += fx[i, d] * vm
            smx += mx[i, d] * wm
    sj = 0.0
    for j in range(qvel.shape[0]):
        sj += tau0[j] * (0.5 * (qv0[j] + qvel[j]))
    if keep:
        keep_velocities(n, body_vel, body_omega, qvel, v0, w0, qv0)
    return h * (sf + sm), h * (sfx + smx), h * sj


@njit(cache=True, nogil=True)
def local_acceleration(body_rot, body_acc, seg, gravity, out, row):
    """out[row] (k, 3) = R_s^T (a_s - g) of the segments ``seg``
    (accelerometers in segment axes, gravity included)."""
    for k in range(seg.shape[0]):
        s = seg[k]
        for i in range(3):
            acc = 0.0
            for j in range(3):
                acc += body_rot[s, j, i] * (body_acc[s, j] - gravity[j])
            out[row, k, i] = acc


@njit(**JIT)
def vehicle_load(f_total, m_total, b, origin, centroid, force, moment, about):
    """The occupant's load on the vehicle body (row ``b`` of its total
    forces and moments about the vehicle origin) as a force and a moment
    about the mount centroid, into ``force``, ``moment`` (3,), and the
    centroid into ``about`` (3,); returns False when the force is not finite."""
    for d in range(3):
        force[d] = f_total[b, d]
        about[d] = centroid[d]
    finite = math.isfinite(force[0]) and math.isfinite(force[1]) and math.isfinite(force[2])
    oc0 = origin[0] - centroid[0]
    oc1 = origin[1] - centroid[1]
    oc2 = origin[2] - centroid[2]
    moment[0] = m_total[b, 0] + (oc1 * force[2] - oc2 * force[1])
    moment[1] = m_total[b, 1] + (oc2 * force[0] - oc0 * force[2])
    moment[2] = m_total[b, 2] + (oc0 * force[1] - oc1 * force[0])
    return finite


@njit(**JIT)
def mount_loads(force, moment_c, q, f_new, f_prev, h_before, dt, out):
    """The mount's nodal forces of an occupant step: ``f_new`` (n, 3) = the
    distribution of ``force`` / ``moment_c`` (`mount._distribute`), and into
    ``out`` (n, 3) the loads of this cycle f_new + h_before (f_new - f_prev)
    / dt (the block's earlier cycles, ``h_before`` [s] in all, carried
    ``f_prev``)."""
    _distribute(force, moment_c, q, f_new)
    for i in range(f_new.shape[0]):
        for d in range(3):
            out[i, d] = f_new[i, d] + h_before * (f_new[i, d] - f_prev[i, d]) / dt


@njit(**JIT)
def after_occupant_step(n, max_accel, qpos, qvel, qacc, body_acc, keep, f_total, m_total, f_ext,
                        m_ext, tau, kept, b, fit, load, nodal, h_before, dt):
    """The occupant's step just taken, in one call (one dispatch, not four):
    its state's quick check (`occupant_state_ok`); with ``keep`` its loads
    kept for the energy account (`keep_loads` into the 5-tuple ``kept``);
    with ``b`` >= 0 its load on the vehicle body b (`vehicle_load` with the
    mount fit ``fit`` = (centroid, q, origin) into ``load`` = (force, moment,
    centroid)) and that load on the mount nodes (`mount_loads` into
    ``nodal`` = (f_new, f_prev, f_out); ``h_before``, ``dt`` [s]).
    Returns (state ok, load finite)."""
    ok = occupant_state_ok(qpos, qvel, qacc, body_acc, n, max_accel)
    if keep:
        keep_loads(n, f_total, m_total, f_ext, m_ext, tau, kept[0], kept[1], kept[2], kept[3],
                   kept[4])
    finite = True
    if b >= 0:
        c, q, o = fit
        force, moment, about = load
        finite = vehicle_load(f_total, m_total, b, o, c, force, moment, about)
        mount_loads(force, moment, q, nodal[0], nodal[1], h_before, dt, nodal[2])
    return ok, finite


@njit(**JIT)
def extrapolate_poses(tau, p0, r0, v0, w0, body_pos, body_rot):
    """The first n = len(p0) segments' poses tau [s] after the block start,
    moving with its velocities: body_pos = p0 + tau v0, body_rot = exp(tau
    [w0]x) r0 (`explicit.kernels.rot_update`, the one rotation-matrix update)."""
    for s in range(p0.shape[0]):
        for d in range(3):
            body_pos[s, d] = p0[s, d] + tau * v0[s, d]
        for i in range(3):
            for j in range(3):
                body_rot[s, i, j] = r0[s, i, j]
        rot_update(body_rot[s], tau * w0[s, 0], tau * w0[s, 1], tau * w0[s, 2])


@njit(**JIT)
def accumulate_block(hf, hm, h, f_seg, m_seg):
    """hf += h f_seg, hm += h m_seg: a sub-cycled block's contact impulses."""
    for s in range(hf.shape[0]):
        for d in range(3):
            hf[s, d] += h * f_seg[s, d]
            hm[s, d] += h * m_seg[s, d]


@njit(**JIT)
def block_mean_load(f_ext, m_ext, f_last, m_last, hf, hm, h, dt_occ):
    """The first n = len(f_last) rows of f_ext, m_ext = the block's mean
    contact load f_last + (hf - h f_last) / dt_occ (hf, hm: the impulses of
    its earlier cycles, h [s] in all; then cleared)."""
    for s in range(f_last.shape[0]):
        for d in range(3):
            f_ext[s, d] = f_last[s, d] + (hf[s, d] - h * f_last[s, d]) / dt_occ
            m_ext[s, d] = m_last[s, d] + (hm[s, d] - h * m_last[s, d]) / dt_occ
            hf[s, d] = 0.0
            hm[s, d] = 0.0
