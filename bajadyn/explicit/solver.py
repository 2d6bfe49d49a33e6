"""Explicit central-difference time integration of the structure.

Contract (the lockstep boundary for the coupling engine):

* ``arrays = prepare(model)`` (constant), ``state = init_state(arrays)``;
* each cycle the caller may read ``state.x`` / ``state.v`` (positions at
  t^n, velocities at t^{n-1/2}), compute extra nodal forces at t^n and call
  ``step(arrays, state, dt, f_extra=..., m_extra=...)``, which advances
  t^n -> t^{n+1};  ``stable_dt(arrays, state)`` gives the element limit
  times the safety factor for the next step.
* ``run(arrays, state, controls, writer=...)`` is the standalone loop:
  time-step control, stability monitoring, energy balance, output.

Cycle n (central difference; Belytschko, Liu, Moran & Elkhodary, Nonlinear Finite Elements for Continua and Structures, 2nd ed., Wiley 2014): loads at t^n -> element forces at x^n ->
velocity update to v^{n+1/2} (nodes, rigid bodies, SPC; enforced dofs get
their prescribed v^{n+1/2}, `_enforce`) -> [output at t^n:
x^n, v^n = (v^{n-1/2} + v^{n+1/2})/2, a^n] -> positions x^{n+1}, rotations
R^{n+1} = exp(dt [w]x) R^n.

Energies (J): kinetic at t^n; internal, external and damping work by the
trapezoidal rule on the leapfrog displacements (the LS-DYNA energy balance, LS-DYNA Theory Manual);
hourglass and belt damping as dissipated work.  Balance:
E_kin + E_int + E_hg + E_damp = E_kin,0 + W_ext, error = the difference
relative to max(E_kin, E_int, |W_ext|, E_kin,0) over the run.
"""
from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import numpy as np

from ..errors import NumericalError
from ..progress import TimeBar
from . import kernels as K
from . import loop as L
from .prepare import KIND_NAMES, StructArrays

# energy scratch layout of the kernels
EN_KE, EN_WI, EN_WE, EN_WD, EN_PI, EN_PE, EN_PD = range(7)


@dataclass
class State:
    """Mutable solver state (n = n_node).  x (n, 3) [m] at t^n; v, w (n, 3)
    [m/s, rad/s] at t^{n-1/2}; rot (n, 3, 3); f_int, m_int, f_ext, m_ext
    (n, 3) of the last cycle; rigid bodies rb_x, rb_v, rb_w, rb_rot;
    element state and results (beam_res (n_beam, 8), rod_res, belt_res,
    belt_eps_max, belt_shift, belt_damp_res (n_belt,) the damping part of
    belt_res [N], shell_res (n_shell, 8), spring_res);
    t [s], cycle, dt_prev = dt^{n-1/2} [s]; energies [J]."""

    x: np.ndarray
    v: np.ndarray
    w: np.ndarray
    rot: np.ndarray
    f_int: np.ndarray
    m_int: np.ndarray
    f_ext: np.ndarray
    m_ext: np.ndarray
    rb_x: np.ndarray
    rb_v: np.ndarray
    rb_w: np.ndarray
    rb_rot: np.ndarray
    beam_res: np.ndarray
    rod_res: np.ndarray
    belt_res: np.ndarray
    belt_eps_max: np.ndarray
    belt_shift: np.ndarray
    belt_damp_res: np.ndarray
    shell_res: np.ndarray
    spring_res: np.ndarray
    en: np.ndarray
    grav: np.ndarray
    t: float = 0.0
    cycle: int = 0
    dt_prev: float = 0.0
    dt_next: float = 0.0               # dt^{n+1/2} of the cycle in progress
    w_int: float = 0.0
    w_ext: float = 0.0
    w_damp: float = 0.0
    e_hg: float = 0.0                  # hourglass work up to t^{n+1/2} of the last cycle [J]
    e_hg_after: float = 0.0            # its part after t^n (excluded at the output point)
    e_belt_damp: float = 0.0
    ke: float = 0.0
    ke0: float = None
    e_scale: float = 0.0
    shell_dt: float = 1e30
    shell_dt_index: int = -1
    v_before: np.ndarray = None          # v^{n-1/2}, kept on output cycles
    enf_u: np.ndarray = None             # enforced dofs: prescribed displacement at t^n [m, rad]
    enf_v: np.ndarray = None             # enforced velocity v^{n+1/2} of the last cycle
    enf_reaction: np.ndarray = None      # reaction at t^n along each enforced dof [N, N m]
    enf_v0: np.ndarray = None            # ACCE dofs: initial (TIC) velocity they start from
    enf_t0: float = 0.0                  # time the enforced displacements are counted from [s]
    enf_cache: dict = field(default_factory=dict)
    hg_f: np.ndarray = None              # hourglass share of f_int, m_int at t^n (shells)
    hg_m: np.ndarray = None
    last_energy: dict = field(default_factory=dict)
    en_scalars: np.ndarray = field(default_factory=lambda: np.zeros(L.N_SC))


def init_state(sa: StructArrays, t0=0.0) -> State:
    """State at t0: positions x0 + u0, velocities v0 (TIC), rotations I."""
    n = sa.n_node
    x = sa.node_x0 + sa.u0
    v = sa.v0.copy()
    w = sa.w0.copy()
    nrb = len(sa.rb_mass)
    rb_v = np.zeros((nrb, 3))
    rb_w = np.zeros((nrb, 3))
    for b in range(nrb):
        sl = slice(sa.rb_ptr[b], sa.rb_ptr[b + 1])
        idx = sa.rb_node[sl]
        r = sa.rb_r0[sl]
        tied = sa.rb_tie[sl] > 0
        if np.any(tied):
            # the body moves with its first tied member (RBE2 independent GRID / CONM2 GRID)
            k = int(np.flatnonzero(tied)[0])
            rb_w[b] = w[idx[k]]
            rb_v[b] = v[idx[k]] - np.cross(rb_w[b], r[k])
        else:
            m = sa.node_mass[idx]
            rb_v[b] = (v[idx] * m[:, None]).sum(axis=0) / m.sum() if m.sum() > 0 else v[idx].mean(0)
        cs = slice(sa.rb_cons_ptr[b], sa.rb_cons_ptr[b + 1])
        if cs.stop > cs.start:          # start on the constraints (mass-metric projection)
            rows = [np.r_[np.zeros(3), d] if kd == 1 else np.r_[d, np.cross(r0, d)]
                    for r0, d, kd in zip(sa.rb_cons_r0[cs], sa.rb_cons_dir[cs], sa.rb_cons_kind[cs])]
            c = np.array(rows)
            minv = np.zeros((6, 6))
            minv[:3, :3] = np.eye(3) / sa.rb_mass[b]
            minv[3:, 3:] = np.linalg.inv(sa.rb_i0[b])
            q = np.r_[rb_v[b], rb_w[b]]
            lam = np.linalg.lstsq(c @ minv @ c.T, c @ q, rcond=None)[0]
            q = q - minv @ c.T @ lam
            rb_v[b], rb_w[b] = q[:3], q[3:]
        v[idx] = rb_v[b] + np.cross(rb_w[b], r)
        w[idx[tied]] = rb_w[b]
    # SPC'd components start at rest
    for i in np.flatnonzero(sa.fix):
        for c in range(3):
            if sa.fix[i] >> c & 1:
                v[i] -= (v[i] @ sa.frame[i, c]) * sa.frame[i, c]
            if sa.fix[i] >> (c + 3) & 1:
                w[i] -= (w[i] @ sa.frame[i, c]) * sa.frame[i, c]
    st = State(
        x=np.ascontiguousarray(x), v=v, w=w, rot=np.tile(np.eye(3), (n, 1, 1)),
        f_int=np.zeros((n, 3)), m_int=np.zeros((n, 3)), f_ext=np.zeros((n, 3)),
        m_ext=np.zeros((n, 3)), rb_x=sa.rb_x0 + 0.0, rb_v=rb_v, rb_w=rb_w,
        rb_rot=np.tile(np.eye(3), (nrb, 1, 1)),
        beam_res=np.zeros((len(sa.beam_id), 8)), rod_res=np.zeros(len(sa.rod_id)),
        belt_res=np.zeros(len(sa.belt_id)), belt_eps_max=np.zeros(len(sa.belt_id)),
        belt_shift=np.full(len(sa.belt_id), np.nan), belt_damp_res=np.zeros(len(sa.belt_id)),
        shell_res=np.zeros((len(sa.shell_id), 8)),
        spring_res=np.zeros(len(sa.spring_id)), en=np.zeros(8), grav=np.zeros(3), t=float(t0))
    ne = len(sa.enf_node)
    st.hg_f = np.zeros((n, 3))
    st.hg_m = np.zeros((n, 3))
    st.enf_u = np.zeros(ne)
    st.enf_v = np.zeros(ne)
    st.enf_reaction = np.zeros(ne)
    # an enforced acceleration starts from the dof's initial velocity (TIC),
    # as LS-DYNA's prescribed acceleration does: a sled decelerated from its
    # impact speed; DISP and VELO tables give the motion itself
    st.enf_v0 = np.zeros(ne)
    st.enf_t0 = float(t0)
    for j in range(ne):
        if int(sa.enf_type[j]) == 3:
            i, c = int(sa.enf_node[j]), int(sa.enf_comp[j])
            e = sa.frame[i, c % 3]
            st.enf_v0[j] = float((sa.v0[i] if c < 3 else sa.w0[i]) @ e)
            (st.v if c < 3 else st.w)[i] += st.enf_v0[j] * e    # SPC zeroed it above
    for b in range(nrb):
        if np.any(sa.u0[sa.rb_node[sa.rb_ptr[b]:sa.rb_ptr[b + 1]]] != 0):
            raise NumericalError("initial displacements (TIC U0 / SPC values) on rigid-body members "
                                 "are not supported")
    return st


def element_dt(sa: StructArrays, st: State):
    """(dt [s], kind name, element id) of the smallest element estimate."""
    got = st.enf_cache.get("_dt_elem")
    if got is None or got[0] is not sa:      # the constant part, once per arrays object
        best = (math.inf, None, -1)
        if len(sa.dt_elem):
            k = int(np.argmin(sa.dt_elem))
            best = (float(sa.dt_elem[k]), int(sa.dt_kind[k]), int(sa.dt_index[k]))
        got = st.enf_cache["_dt_elem"] = (sa, best)
    best = got[1]
    if st.shell_dt_index >= 0 and st.shell_dt < best[0]:
        best = (st.shell_dt, 3, st.shell_dt_index)
    return best


_NONE3 = np.zeros((0, 3))


@dataclass
class _CycleArgs:
    """The argument tuples of one structure cycle's compiled calls for one
    (arrays, state) pair, built once (`_cycle_args`): the state's arrays are
    updated in place, so the tuples stay valid (one dispatch costs ~0.27 us
    per array argument: building them per cycle would add to it).  An element
    family's tuple is None when the model has none of it."""

    sa: StructArrays
    loads: tuple            # begin_forces, before f_extra, m_extra
    begin: tuple            # begin_forces, after them
    beam: tuple
    rod: tuple
    belt: tuple
    shell_a: tuple          # shell_forces before dt_rate
    shell_b: tuple          # and after it
    spring: tuple
    nodes: tuple            # velocity_update between (dt_old, dt_new) and (alpha, en)
    rigid: tuple            # rigid_velocity_update likewise
    enforce_a: tuple        # finish_velocity after (t, dto, dt, alpha), before t0
    enforce_b: tuple        # after t0
    energy: tuple           # finish_energy after dt (no enforced dofs)
    enforced: bool          # the model has enforced dofs (finish_velocity, else finish_energy)
    position: tuple         # position_update after dt
    rigid_position: tuple   # rigid_position_update after dt


def _cycle_args(sa: StructArrays, st: State):
    """`_CycleArgs` of ``sa``, ``st`` (cached on the state per arrays object;
    built again if ``st.x`` or ``st.v`` was replaced by another array)."""
    got = st.enf_cache.get("_cycle_args")
    if got is not None and got.sa is sa and got.begin[1] is st.v and got.position[2] is st.x:
        return got
    seg_ptr, seg = enforced_segments(sa)
    ne = len(sa.enf_node)
    v_old, w_old = np.zeros((ne, 3)), np.zeros((ne, 3))

    def has(a):
        return a.shape[0] > 0

    rb = has(sa.rb_mass)
    got = _CycleArgs(
        sa=sa,
        loads=(sa.load_node, sa.load_comp, sa.load_val, sa.load_table, sa.load_delay, sa.tab_ptr,
               sa.tab_x, sa.tab_y, sa.tab_extrap, sa.grav_table, sa.grav_delay,
               np.ascontiguousarray(np.asarray(sa.grav_vec, float).reshape(-1, 3))),
        begin=(sa.enf_node, st.v, st.w, v_old, w_old, st.f_ext, st.m_ext, st.f_int, st.m_int,
               st.hg_f, st.hg_m, st.grav),
        beam=(st.x, st.rot, sa.beam_conn, sa.beam_off, sa.beam_e0, sa.beam_l0, sa.beam_ka,
              sa.beam_kt, sa.beam_kz, sa.beam_ky, st.f_int, st.m_int, st.beam_res)
        if has(sa.beam_conn) else None,
        rod=(st.x, sa.rod_conn, sa.rod_l0, sa.rod_ea, st.f_int, st.rod_res)
        if has(sa.rod_conn) else None,
        belt=(st.x, st.v, sa.belt_conn, sa.belt_lu, sa.belt_lmin, sa.belt_load, sa.belt_unload,
              sa.belt_damp, sa.tab_ptr, sa.tab_x, sa.tab_y, sa.tab_extrap, st.belt_eps_max,
              st.belt_shift, st.f_int, st.belt_res, st.belt_damp_res)
        if has(sa.belt_conn) else None,
        shell_a=(st.x, st.v, st.w, sa.shell_conn, sa.shell_t, sa.shell_e, sa.shell_nu,
                 sa.shell_rho, sa.shell_bend, sa.shell_hg) if has(sa.shell_conn) else None,
        shell_b=(st.shell_res, st.f_int, st.m_int, st.hg_f, st.hg_m),
        spring=(st.x, sa.node_x0, st.rot, sa.frame, sa.spring_dof, sa.spring_k, st.f_int,
                st.m_int, st.spring_res) if has(sa.spring_dof) else None,
        nodes=(sa.node_mass, sa.node_j, sa.tfree, sa.rfree, sa.fix, sa.frame, st.v, st.w,
               st.f_ext, st.m_ext, st.f_int, st.m_int, st.grav),
        rigid=(sa.rb_ptr, sa.rb_node, sa.rb_r0, sa.rb_tie, sa.rb_mass, sa.rb_i0, sa.rb_cons_ptr,
               sa.rb_cons_r0, sa.rb_cons_dir, sa.rb_cons_kind, st.rb_x, st.rb_v, st.rb_w,
               st.rb_rot, st.v, st.w, st.f_ext, st.m_ext, st.f_int, st.m_int, st.grav)
        if rb else None,
        enforce_a=(sa.node_mass, sa.node_j, sa.frame, sa.enf_node, sa.enf_comp, sa.enf_type,
                   sa.enf_delay, sa.enf_scale, sa.enf_table, st.enf_v0),
        enforce_b=(sa.tab_ptr, sa.tab_x, sa.tab_y, sa.tab_extrap, seg_ptr, seg, v_old, w_old,
                   st.x, st.v, st.w, st.f_ext, st.m_ext, st.f_int, st.m_int, st.grav, st.enf_u,
                   st.enf_v, st.enf_reaction, sa.belt_conn, st.belt_damp_res, st.hg_f, st.hg_m,
                   has(sa.shell_conn), st.en, st.en_scalars),
        energy=(st.x, st.v, st.w, sa.belt_conn, st.belt_damp_res, st.hg_f, st.hg_m,
                has(sa.shell_conn), st.en, st.en_scalars),
        enforced=ne > 0,
        position=(sa.tfree, sa.rfree, st.x, st.v, st.w, st.rot),
        rigid_position=(sa.rb_ptr, sa.rb_node, sa.rb_r0, sa.rb_tie, st.rb_x, st.rb_v, st.rb_w,
                        st.rb_rot, st.x, st.rot) if rb else None)
    st.enf_cache["_cycle_args"] = got
    return got


def _forces(a, st, dt_rate, f_extra, m_extra):
    """Loads, gravity and the element forces at t^n (`loop.begin_forces`,
    then each family's kernel; ``a`` the `_CycleArgs`), with the trapezoid's
    first half of the belt damping and hourglass work (`State.e_belt_damp`,
    `State.e_hg`)."""
    L.begin_forces(st.t, *a.loads, _NONE3 if f_extra is None else f_extra,
                   _NONE3 if m_extra is None else m_extra, *a.begin)
    if a.beam is not None:
        K.beam_forces(*a.beam)
    if a.rod is not None:
        K.rod_forces(*a.rod)
    if a.belt is not None:
        # the dashpot's work by the trapezoid: half the cycle at v^{n-1/2}
        # here, half at v^{n+1/2} after the velocity update
        st.e_belt_damp += 0.5 * K.belt_forces(*a.belt) * dt_rate
    if a.shell_a is not None:
        dts, ids, php = K.shell_forces(*a.shell_a, dt_rate, *a.shell_b)
        st.shell_dt = float(dts)
        st.shell_dt_index = int(ids)
        # the hourglass work by the same trapezoid (php * dt alone books the
        # whole cycle at the lagged velocity: O(dt c/m) at the Courant step)
        st.e_hg += 0.5 * php * dt_rate
    if a.spring is not None:
        K.spring_forces(*a.spring)


def _velocity(a, st, dt, alpha):
    """The velocity update to v^{n+1/2} (nodes, rigid bodies), then
    `loop.finish_velocity` (enforced dofs, second halves, energy
    increments; `loop.finish_energy` without enforced dofs).  Returns -1
    or the index of a node whose velocity is not finite."""
    st.en[:] = 0.0
    bad = K.velocity_update(st.dt_prev, dt, *a.nodes, alpha, st.en)
    if a.rigid is not None:
        bad2 = K.rigid_velocity_update(st.dt_prev, dt, *a.rigid, alpha, st.en)
        if bad < 0:
            bad = bad2
    sc = st.en_scalars
    sc[L.SC_BELT_DAMP] = st.e_belt_damp
    sc[L.SC_HG] = st.e_hg
    sc[L.SC_HG_AFTER] = st.e_hg_after
    sc[L.SC_W_INT] = st.w_int
    sc[L.SC_W_EXT] = st.w_ext
    sc[L.SC_W_DAMP] = st.w_damp
    if a.enforced:
        L.finish_velocity(st.t, st.dt_prev, dt, alpha, *a.enforce_a, st.enf_t0, *a.enforce_b)
    else:
        L.finish_energy(dt, *a.energy)
    st.e_belt_damp = float(sc[L.SC_BELT_DAMP])
    st.e_hg = float(sc[L.SC_HG])
    st.e_hg_after = float(sc[L.SC_HG_AFTER])
    st.w_int = float(sc[L.SC_W_INT])
    st.w_ext = float(sc[L.SC_W_EXT])
    st.w_damp = float(sc[L.SC_W_DAMP])
    st.ke = float(sc[L.SC_KE])
    return bad


def _positions(a, dt):
    """Positions and rotations to t^{n+1} (nodes, rigid bodies)."""
    K.position_update(dt, *a.position)
    if a.rigid_position is not None:
        K.rigid_position_update(dt, *a.rigid_position)


def compute_forces(sa: StructArrays, st: State, dt_rate, f_extra=None, m_extra=None):
    """Loads at st.t and internal forces at st.x (velocity-dependent terms
    from v^{n-1/2}); fills st.f_ext, st.m_ext, st.f_int, st.m_int, st.grav."""
    _forces(_cycle_args(sa, st), st, dt_rate, f_extra, m_extra)


def step(sa: StructArrays, st: State, dt, f_extra=None, m_extra=None, on_velocity=None,
         damping=0.0):
    """Advance one cycle t^n -> t^n + dt.  ``f_extra`` / ``m_extra``
    (n_node, 3) [N, N m]: extra external nodal loads at t^n (coupling).
    ``on_velocity(sa, st)`` is called after the velocity update, before
    positions move (the output point of t^n; ``st.v_before`` then holds
    v^{n-1/2}).  ``damping``: mass-proportional coefficient alpha [1/s].
    Raises `NumericalError` on a non-finite velocity.  The compiled calls:
    `loop.begin_forces`, the element kernels, the velocity kernels,
    `loop.finish_velocity` or `loop.finish_energy`, the position kernels
    (module `loop`: why not one compiled driver)."""
    dt_rate = st.dt_prev if st.cycle else 0.0
    st.dt_next = dt
    a = _cycle_args(sa, st)
    _forces(a, st, dt_rate, f_extra, m_extra)
    if on_velocity is not None:
        if st.v_before is None or st.v_before.shape != st.v.shape:
            st.v_before = np.empty_like(st.v)
        st.v_before[:] = st.v
    bad = _velocity(a, st, dt, damping)
    if st.ke0 is None:
        st.ke0 = st.ke
    if bad >= 0:
        raise NumericalError(_nan_message(sa, st, bad, dt))
    if on_velocity is not None:
        on_velocity(sa, st)
    _positions(a, dt)
    st.t += dt
    st.cycle += 1
    st.dt_prev = dt


def _segments(sa, k):
    """Pieces (s0, y0, slope, F1(s0), F2(s0)) of table row ``k`` on s >= 0,
    with its extrapolation (linear from the end segments for EXTRAP 0,
    held end values otherwise); F1, F2 the first and second integrals
    from s = 0 (exact: the table is piecewise linear)."""
    x = sa.tab_x[sa.tab_ptr[k]:sa.tab_ptr[k + 1]]
    y = sa.tab_y[sa.tab_ptr[k]:sa.tab_ptr[k + 1]]
    hold = sa.tab_extrap[k] != 0 or len(x) == 1

    def slope(a, b):
        return (y[b] - y[a]) / (x[b] - x[a]) if x[b] > x[a] else 0.0

    pts = [0.0] + [float(v) for v in x if v > 0.0]
    pieces = []
    for j, s0 in enumerate(pts):
        val = K.table_eval(sa.tab_ptr, sa.tab_x, sa.tab_y, sa.tab_extrap, k, s0)
        if len(x) == 1:
            a = 0.0
        elif s0 < x[0]:
            a = 0.0 if hold else slope(0, 1)
        elif s0 >= x[-1]:
            a = 0.0 if hold else slope(len(x) - 2, len(x) - 1)
        else:
            i = int(np.searchsorted(x, s0, side="right")) - 1
            a = slope(i, i + 1)
        pieces.append([s0, val, a, 0.0, 0.0])
    for j in range(1, len(pieces)):
        s0, y0, a, f1, f2 = pieces[j - 1]
        h = pieces[j][0] - s0
        pieces[j][3] = f1 + y0 * h + a * h * h / 2.0
        pieces[j][4] = f2 + f1 * h + y0 * h * h / 2.0 + a * h ** 3 / 6.0
    return np.array(pieces)


def enforced_segments(sa):
    """(seg_ptr (n_table + 1,), seg (m, 5)): the `_segments` pieces of every
    table an enforced VELO / ACCE dof uses (other tables: no rows), for
    `loop.enforced_displacement`."""
    n_tab = len(sa.tab_ptr) - 1
    used = {int(k) for k, typ in zip(sa.enf_table, sa.enf_type) if int(typ) in (2, 3)}
    rows, ptr = [], [0]
    for k in range(max(n_tab, 0)):
        if k in used:
            rows.append(_segments(sa, k))
        ptr.append(ptr[-1] + (len(rows[-1]) if k in used else 0))
    seg = np.concatenate(rows) if rows else np.zeros((0, 5))
    return np.array(ptr, np.int64), np.ascontiguousarray(seg, float)


def enforced_history(sa, st, j, t):
    """Prescribed displacement [m, rad] of enforced dof ``j`` at time t
    (`loop.enforced_displacement`: DISP, VELO, ACCE from the dof's initial
    velocity, counted from ``st.enf_t0``)."""
    seg_ptr, seg = _cycle_args(sa, st).enforce_b[4:6]
    return float(L.enforced_displacement(
        int(j), float(t), sa.enf_type, sa.enf_delay, sa.enf_scale, sa.enf_table, st.enf_v0,
        st.enf_t0, sa.tab_ptr, sa.tab_x, sa.tab_y, sa.tab_extrap, seg_ptr, seg))


ENERGY_FLOOR = 1e-12    # J: below this energy scale the balance error is not a ratio


def energies(st: State) -> dict:
    """Energy balance at the t^n of the last `step` (before its position
    update), J.  internal excludes hourglass and belt damping work."""
    en = st.en
    w_int = st.w_int - en[EN_PI]
    w_ext = st.w_ext - en[EN_PE]
    w_damp = st.w_damp - en[EN_PD]
    e_hg = st.e_hg - st.e_hg_after
    e_int = w_int - e_hg - st.e_belt_damp
    e_damp = -w_damp + st.e_belt_damp
    total = st.ke + e_int + e_hg + e_damp
    ke0 = st.ke0 or 0.0
    ref = ke0 + w_ext
    st.e_scale = max(st.e_scale, abs(st.ke), abs(e_int), abs(w_ext), abs(ke0))
    # below ENERGY_FLOOR (a model at rest: the t = 0 frame's 1e-23 J of rounding)
    # the ratio means nothing: 0, which the balance check then never trips on
    err = (total - ref) / st.e_scale if st.e_scale > ENERGY_FLOOR else 0.0
    ratio = total / ref if ref != 0 else 1.0
    out = dict(kinetic=st.ke, internal=e_int, hourglass=e_hg, damping=e_damp,
               external_work=w_ext, total=total, error=err, ratio=ratio)
    st.last_energy = out
    return out


def _nan_message(sa, st, bad, dt):
    dte, kind, idx = element_dt(sa, st)
    ctrl = sa.describe_element(kind, idx) if kind is not None else "none"
    gid = int(sa.node_id[bad])
    m = sa.node_mass[bad]
    return (f"non-finite velocity at GRID {gid} at t = {st.t:.6g} s (cycle {st.cycle}, dt = {dt:.3g} s). "
            f"Likely cause: a time step above the stability limit (smallest element estimate "
            f"{dte:.3g} s, {ctrl}), a nearly massless node (GRID {gid} mass {m:.3g} kg, rotary "
            f"inertia {sa.node_j[bad]:.3g} kg m²), or an unbounded load.")


@dataclass
class Controls:
    """Time controls (SI).  end_time [s]; step_factor (PARAM,STEPFCT,
    default 0.9); initial_step (PARAM,INISTEP; default the stable step);
    min_step (PARAM,MINSTEP; default 1/20 of the first step: the run stops
    below it); max_step (PARAM,MAXSTEP); output_dt [s] (default
    end_time/200); energy_tol: relative energy-balance error that stops the
    run (default 0.05); damping alpha [1/s]; growth: max dt ratio per cycle."""

    end_time: float
    step_factor: float = 0.9
    initial_step: float = None
    min_step: float = None
    max_step: float = None
    output_dt: float = None
    energy_tol: float = 0.05
    damping: float = 0.0
    growth: float = 1.02
    max_cycles: int = None


def stable_dt(sa, st, ctl: Controls):
    """Next step: step_factor x element limit, capped by max_step and growth."""
    dte, kind, idx = element_dt(sa, st)
    if not math.isfinite(dte):
        dte = ctl.max_step or ctl.end_time / 1000.0
    dt = ctl.step_factor * dte
    if ctl.max_step:
        dt = min(dt, ctl.max_step)
    if st.dt_prev > 0:
        dt = min(dt, ctl.growth * st.dt_prev)
    return dt, dte, kind, idx


ENERGY_CAUSE = ("an instability (time step too large for a stiff element or spring), "
                "hourglassing, or energy input not counted as external work")


def check_energy_balance(sa, st, ctl, label="energy balance", cause=ENERGY_CAUSE):
    """`energies(st)` at the velocity point of the cycle; raises `NumericalError`
    when the balance error exceeds ``ctl.energy_tol`` (after cycle 10 and once
    the energy scale is above ENERGY_FLOOR: `energies` gives 0 below it), naming the fastest node and the
    likely ``cause``.  The time loops (`run`, the coupled run) call it."""
    e = energies(st)
    if abs(e["error"]) > ctl.energy_tol and st.cycle > 10:
        vmax = np.argmax(np.einsum("ij,ij->i", st.v, st.v))
        raise NumericalError(
            f"{label} error {100 * e['error']:.2f} % exceeds {100 * ctl.energy_tol:g} % at "
            f"t = {st.t:.6g} s (cycle {st.cycle}); fastest node GRID {int(sa.node_id[vmax])}. "
            f"Likely cause: {cause}.")
    return e


def run(sa: StructArrays, st: State, ctl: Controls, output=None, progress=None, log=None,
        cycle=None, dt_cap=math.inf, label="energy balance", cause=ENERGY_CAUSE, log_extra="",
        check_every=500):
    """The time loop (the only one: the coupled run plugs its exchange in as
    ``cycle``).  Integrates to ``ctl.end_time``.  ``output(sa, st, energies)``
    is called at t = 0, every ``ctl.output_dt`` and at the end (at the
    velocity point of the cycle); the energy balance is checked there and
    every ``check_every`` cycles (`check_energy_balance` with ``label``,
    ``cause``).  ``cycle(dt, on_velocity, end_block=..., t_stop=...)`` advances one cycle
    (default `step`); ``end_block`` is True when an output frame or the end
    comes after it (a sub-cycled occupant ends its block there), ``t_stop``
    the time of the next output frame or the end [s].
    ``dt_cap`` [s] caps an INISTEP.  Returns a summary dict (cycles, dt
    figures, controlling element, wall time, wall per cycle, final
    energies).  Raises `NumericalError` (NaN, dt below min_step, energy
    error above energy_tol)."""
    if cycle is None:
        def cycle(dt, on_velocity, end_block, t_stop):
            step(sa, st, dt, on_velocity=on_velocity, damping=ctl.damping)
    out_dt = ctl.output_dt or ctl.end_time / 200.0
    compute_forces(sa, st, 0.0)          # shells' first estimate
    st.shell_res[:] = 0.0
    dt0, dte0, kind0, idx0 = stable_dt(sa, st, ctl)
    if ctl.initial_step:
        dt0 = min(ctl.initial_step, dt_cap)
    min_step = ctl.min_step if ctl.min_step else dt0 / 20.0
    summary = dict(dt_initial=dt0, dt_element=dte0, step_factor=ctl.step_factor,
                   controlling=sa.describe_element(kind0, idx0) if kind0 is not None else "none",
                   min_step=min_step)
    if log:
        log(f"time step {dt0:.4g} s = {ctl.step_factor} x {dte0:.4g} s ({summary['controlling']})"
            f"{log_extra}; {int(math.ceil(ctl.end_time / dt0))} cycles to {ctl.end_time:g} s")
    prog = TimeBar(ctl.end_time, progress)
    wall0 = _time.perf_counter()
    dt_min_seen = math.inf

    def check(sa_, st_):
        check_energy_balance(sa_, st_, ctl, label=label, cause=cause)

    def check_and_output(sa_, st_):
        e = check_energy_balance(sa_, st_, ctl, label=label, cause=cause)
        if output is not None:
            output(sa_, st_, e)

    try:
        t_end, next_out = ctl.end_time, 0.0
        while True:
            dt, dte, kind, idx = stable_dt(sa, st, ctl)
            if st.cycle == 0:
                dt = dt0
            if dt < min_step:
                ctrl = sa.describe_element(kind, idx) if kind is not None else "none"
                raise NumericalError(
                    f"time step {dt:.3g} s fell below MINSTEP {min_step:.3g} s at t = {st.t:.6g} s "
                    f"(cycle {st.cycle}); controlling element {ctrl} (estimate {dte:.3g} s). Likely "
                    "cause: a collapsing (inverted or crushed) element or a very short one.")
            dt_min_seen = min(dt_min_seen, dt)
            last = st.t >= t_end - 1e-9 * dt
            is_out = last or st.t >= next_out - 0.5 * dt
            t_after, nxt = st.t + dt, next_out
            if is_out:
                while nxt <= t_after - 0.5 * dt:
                    nxt += out_dt
            end_block = t_after >= nxt - 0.5 * dt or t_after >= t_end - 1e-9 * dt
            if is_out:
                cb = check_and_output
            elif check_every and st.cycle % check_every == 0:
                cb = check
            else:
                cb = None
            cycle(dt, cb, end_block=end_block, t_stop=min(nxt, t_end))
            next_out = nxt
            if st.cycle % 256 == 0 or last:
                prog.update(min(st.t, t_end))
            if last:
                break
            if ctl.max_cycles and st.cycle >= ctl.max_cycles:
                break
    finally:
        prog.close()
    wall = _time.perf_counter() - wall0
    summary.update(cycles=st.cycle, wall_time=wall, wall_per_cycle=wall / max(st.cycle, 1),
                   dt_min=dt_min_seen, t_end=st.t - st.dt_prev, energies=dict(st.last_energy))
    return summary
