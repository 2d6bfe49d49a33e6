"""Coupled run: the explicit FE structure carries the ATB occupant's vehicle.

``bajadyn run case.dat case.ain`` with ``PARAM,ATBVEH,<SET1 id>`` in the
deck: the occupant's vehicle body (its planes, belt anchors and vehicle
ellipsoids) is carried rigidly by the SET1's GRIDs (a `Mount`), so the
structure and the occupant load each other.  Scope of version 1:

* one vehicle (the ``.ain`` must have exactly one); its frame at t = 0 is
  the C-card frame read in the FE basic frame (same axes and origin; both
  decks are SI inside bajadyn whatever units they were written in);
* the C-card pulse and initial velocity are **not** applied: the FE
  model's loads and initial velocities drive the vehicle (written to the
  log and to the results attribute ``vehicle_pulse``);
* occupant segments whose initial velocity refers to the vehicle (G.2
  reference 0) start with the vehicle's rigid velocity field at t = 0;
* every base segment free (``anchor_base="none"``, ATB's default): the
  reaction of a joint to the vehicle would not reach the structure;
* the occupant's ground planes/ellipsoids stay fixed in space;
* no contact between occupant ellipsoids and FE nodes or elements (the
  thesis' real coupling: next step).

Lockstep cycle n (one dt = the FE stable step, capped by the occupant's
step ``occupant_dt``; the occupant is stepped with the same dt):

1. vehicle pose at t^n from the mount nodes' positions x^n (exact level);
   vehicle velocity at t^n extrapolated linearly from the rigid fits of
   the two last nodal velocity samples (v^{n-1/2}, v^{n-3/2}; at cycle 1
   v^0), acceleration = their difference quotient (a^{n-1}, lagging);
2. one semi-implicit Euler step of the occupant: forces at (q^n, v^n)
   with the vehicle at t^n, committed; v^{n+1}, q^{n+1};
3. the occupant's load on the vehicle of that same force evaluation
   (``f_total[n_seg]``, ``m_total[n_seg]`` about the vehicle origin: plane
   contacts on vehicle planes, belt points on the vehicle, contacts with
   vehicle ellipsoids) moved to the mount centroid and distributed over
   the nodes (`Mount.distribute`), passed as ``f_extra`` to the FE step of
   the same cycle (loads at t^n -> v^{n+1/2} -> x^{n+1}).

With a constant dt the impulses match exactly: the FE momentum changes by
dt F^n, the occupant's by -dt F^n, so P_FE(v^{n-1/2}) + p_occ(v^n) is
constant for n >= 1 (it differs from its t = 0 value by dt F^0 / 2 because
the first FE velocity update is a half step).  That quantity is written
as ``coupled/momentum``.

The occupant is advanced with `bajadyn.occupant.dynamics.step_euler`
(the body of `bajadyn.occupant.state.step` for ``method="euler"``)
followed by `bajadyn.occupant.state.check_state`: ``state.step`` ends
with a fresh force evaluation at (q^{n+1}, vehicle at t^n) which would
overwrite the reaction that actually changed the occupant's momentum and
cost a second force evaluation per cycle.
"""
from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np

from ..ain import read_ain
from ..errors import InputError, NumericalError
from ..explicit.command import (controls_from_model, declare_structure_series, hourglass_from_model,
                                mass_scaling_attr, output_nodes, rotary_scale_from_model,
                                structure_frame, write_mesh)
from ..explicit.command import STRUCTURE_KERNELS
from ..explicit.prepare import case_value, mass_scaling_from_model, prepare
from ..explicit.solver import ENERGY_FLOOR, init_state, stable_dt, step
from ..explicit.solver import run as run_structure_loop
from ..jit_cache import announce_compile
from ..model.params import ignored_warning
from ..occupant import dynamics
from ..occupant.model import build_occupant_model
from ..occupant.run import occupant_frame_writer
from ..occupant.state import check_state
from ..occupant.state import init_state as occupant_init_state
from ..occupant.state import set_from_poses
from ..occupant.tree import kernel_arrays
from ..results import ResultsWriter, default_output
from .contact import FEContact
from .exchange import (accumulate_block, after_occupant_step, block_mean_load,
                       extrapolate_poses, gather_loads, low_pass_vehicle, momentum,
                       occupant_work, vehicle_kinematics)
from .instruments import DEFAULT_INSTRUMENT_DT, Instruments
from .mount import _power, integer_param, mount_from_model

log = logging.getLogger("bajadyn.coupled")

REFUSAL = ("coupled structure + occupant runs are not available for this deck: the deck needs "
           "PARAM,ATBVEH,<SET1 id> naming the GRIDs that carry the occupant's vehicle "
           "(see docs/deck-format.md); otherwise run the deck and the occupant file separately")

__all__ = ["CoupledRun", "run_coupled", "REFUSAL"]

VEHICLE_FILTER = math.exp(-0.5)   # per block: the filter's time constant is two blocks


class CoupledRun:
    """The coupled state and its lockstep cycle.

    ``model``: the FE `Model`; ``om``: the `OccupantModel`; ``ka``: the
    occupant's kernel arrays (default ``kernel_arrays(om)``; the C-card
    pulse and v0 are zeroed here); ``ctl``: the FE `Controls`;
    ``occupant_dt``: the occupant's largest step [s].
    Attributes after `cycle`: ``force``, ``moment_c`` (the occupant's load
    on the vehicle at t^n, N and N m about the mount centroid ``centroid``),
    ``f_nodes`` (n, 3) the nodal forces of the mount, ``interface_work`` [J]
    (work of those forces on the structure so far)."""

    def __init__(self, model, om, ctl, ka=None, hourglass=0.1, rotary_scale=1.0,
                 rotary_max=100.0, occupant_dt=5e-5, ost=None, subcycle=1, mass_scaling=None):
        self.model, self.om, self.ctl = model, om, ctl
        ka = kernel_arrays(om) if ka is None else ka
        self.pulse_ignored = bool(np.any(ka.veh_pulse_num > 0)) or bool(np.any(ka.veh_v0 != 0))
        self.ka = ka._replace(veh_pulse_num=np.zeros_like(ka.veh_pulse_num),
                              veh_v0=np.zeros_like(ka.veh_v0))
        self.sa = prepare(model, hourglass=hourglass, rotary_scale=rotary_scale,
                          rotary_max=rotary_max, mass_scaling=mass_scaling,
                          step_factor=ctl.step_factor)
        self.sa_step = self.sa           # the arrays stepped (settling: loads removed)
        self.fst = init_state(self.sa)
        self.nv = om.n_seg
        self.fe = FEContact(model, om, self.ka, self.sa.node_mass) \
            if len(model.contact_id) else None
        self.mount = None
        if model.param("ATBVEH") is not None or "ATBVEH" in model.params or self.fe is None:
            if om.n_vehicle != 1:
                raise InputError(f"{om.source}: a coupled run needs exactly one vehicle (C cards) "
                                 f"in the occupant file, found {om.n_vehicle}")
            self.mount = mount_from_model(model, self.ka.veh_origin[0], self.ka.veh_rot[0],
                                          x0=self.fst.x)
            if self.mount is None:
                raise InputError(REFUSAL)
        self.occupant_dt = float(occupant_dt)
        self.ost = occupant_init_state(om, self.ka) if ost is None else ost
        self.f_extra = np.zeros((self.sa.n_node, 3))   # the mount's and contacts' loads only
        self.force = np.zeros(3)
        self.moment_c = np.zeros(3)
        self.centroid = np.zeros(3)
        self.f_nodes = np.zeros((self.mount.n if self.mount else 0, 3))
        self.interface_work = 0.0
        self.settle_damping = 0.0        # 1/s, mass-proportional drag on the occupant (settling)
        self.subcycle = max(1, int(subcycle))     # FE cycles per occupant step
        self.occ_cap = float(occupant_dt)         # the occupant's largest step [s] (run() lowers it)
        self._k = 0                               # FE cycle within the current block
        self._blk_h = 0.0                         # sum of the block's earlier FE steps [s]
        self._blk_hf = np.zeros((om.n_seg, 3))    # sum h f_seg, h m_seg of those cycles
        self._blk_hm = np.zeros((om.n_seg, 3))
        # the mount fit of the block start (centroid, node offsets q, vehicle origin), in place
        nm = self.mount.n if self.mount else 0
        self._veh_fit = (np.zeros(3), np.zeros((nm, 3)), np.zeros(3))
        # sub-cycled without FE contacts: the occupant steps at its block's start
        # and the structure carries that step's load through the block (`_begin_block`)
        self._start_scheme = self.subcycle > 1 and self.fe is None
        self._n_blk = 1                           # FE cycles of the current block (start scheme)
        self._t_occ = 0.0                         # the occupant's clock (start scheme) [s]
        self._t_block = 0.0
        self._pose0 = None
        self._f_mount_prev = np.zeros((self.mount.n if self.mount else 0, 3))
        self._f_mount_new = np.zeros((self.mount.n if self.mount else 0, 3))
        self._f_mount_last = np.zeros((self.mount.n if self.mount else 0, 3))  # a block's end
        self._mount_idx = self.mount.idx if self.mount else np.zeros(0, np.int64)
        # the FE contacts' nodal loads (arrays the contacts fill in place), for gather_loads
        self._slaves = (self.fe.slave_node, self.fe.f_slave) if self.fe is not None else \
            (np.zeros(0, np.int64), np.zeros((0, 3)))
        free = self.sa.node_mass.copy()
        free[self.sa.rb_node] = 0.0
        self._free_mass = free                    # kg, 0 on rigid-body members (momentum)
        self.p_total = np.zeros(3)
        self.track_momentum = False               # p_total every cycle, not only at outputs
        self.instruments = None                   # an `Instruments` to record into
        self.account_energy = True
        self._reset_energy()
        # (t, v_origin, omega) of the last two rigid fits of the nodal velocities
        self._samples = np.zeros((2, 7))
        self._n_samples = 0
        self._veh_filter = None       # sub-cycled: (2, 3) v_origin, omega low-passed
        n, nq = om.n_seg, len(self.ost.qvel)
        # the occupant's last step for its energy account (`_account_occupant`):
        # velocities before it, its loads (total, external), joint forces
        self._occ_v0, self._occ_w0, self._occ_qv0 = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(nq)
        self._occ_loads = (np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)),
                           np.zeros(nq))
        self._start_occupant()

    # ------------------------------------------------------------------
    def _vehicle_kinematics(self):
        """Pose at st.t from x^n; velocity extrapolated to t^n from the fits of
        the last two velocity samples; acceleration their difference quotient."""
        fst, m = self.fst, self.mount
        if m is None:
            return None, None, None
        s = self.ost
        t_s = fst.t - 0.5 * fst.dt_prev      # v^{n-1/2} (cycle 0: v^0 at t^0)
        c, q, o = self._veh_fit
        self._n_samples = vehicle_kinematics(
            fst.x, fst.v, m.idx, m.p0, m.o_rel, m.rot0, t_s, fst.t, self._samples,
            self._n_samples, self.nv, s.body_pos, s.body_rot, s.body_vel, s.body_omega,
            s.body_acc, s.body_alpha, c, q, o)
        if self.subcycle > 1 and not self._start_scheme:
            self._filter_vehicle_velocity()
        return c, q, o

    def _filter_vehicle_velocity(self):
        """Sub-cycled runs: the vehicle's velocity and angular velocity for the
        occupant step, low-passed (first order, time constant two blocks).  The
        occupant's vehicle-plane contacts damp and rub against the plane's
        velocity, sampled once per block and acting on the structure through
        the mount until the next: for the mount nodes' own vibration at periods
        near the block (tens of kHz) that delayed damping is an anti-damping,
        which pumped the seated car's frame (20-45 W of mount work into a 45 Hz
        mode at OCCSUB 8 under DAMP 20 settling; none in lockstep, none with the
        vehicle velocity set to zero: docs/coupled.md, session 9).  The filter
        takes that content out; at 45 Hz it delays the velocity by a / (1 - a)
        = 1.5 blocks (~33 us at OCCSUB 8).  It also reaches the vehicle's
        velocity in the results and the anchor accelerations' w x v term.
        Lockstep runs are unchanged."""
        s, b = self.ost, self.nv
        if self._veh_filter is None:
            self._veh_filter = np.array([s.body_vel[b], s.body_omega[b]])
            return
        low_pass_vehicle(self._veh_filter, s.body_vel, s.body_omega, b, VEHICLE_FILTER)

    def _rigid_fe_velocity(self, v):
        """(origin, v_origin, omega) of the vehicle's rigid velocity field
        fitted to the nodal velocities v: the mount's fit, or without a
        mount the mass-weighted mean translation (about the vehicle origin
        of the C card, or the basic origin)."""
        if self.mount is not None:
            c, r, o, q = self.mount.pose(self.fst.x)
            vc, w = self.mount.velocity(q, v)
            return o, vc + np.cross(w, o - c), w
        m = self.sa.node_mass
        vm = (m[:, None] * v).sum(axis=0) / m.sum() if m.sum() > 0 else np.zeros(3)
        o = self.ka.veh_origin[0] if len(self.ka.veh_origin) else np.zeros(3)
        return o, vm, np.zeros(3)

    def _start_occupant(self, v=None):
        """Put the vehicle at its FE pose and velocity at t = 0; occupant
        segments with a vehicle-relative initial velocity move with the
        FE's rigid velocity field of ``v`` (default the TIC velocities)."""
        om, s = self.om, self.ost
        self._vehicle_kinematics()
        self._n_samples = 0
        self._veh_filter = None
        o, vo, w = self._rigid_fe_velocity(self.fst.v if v is None else v)
        n = om.n_seg
        rot, pos = s.body_rot[:n].copy(), s.body_pos[:n].copy()
        vel, omega = s.body_vel[:n].copy(), s.body_omega[:n].copy()
        if len(om.init_root_ref) and om.init_root_ref[0, 0] == 0:
            vel = vo + np.cross(w, pos - o)
            omega = np.tile(w, (n, 1))
        self._set_occupant(rot, pos, omega, vel)

    def _set_occupant(self, rot, pos, omega, vel):
        """Joint coordinates from segment poses/velocities, keeping the
        vehicle rows (set_from_poses resets them to the C card)."""
        ka, s, b = self.ka, self.ost, self.nv
        has_veh = s.body_pos.shape[0] > b + 1
        if has_veh:
            veh = [a[b].copy() for a in (s.body_pos, s.body_rot, s.body_vel, s.body_omega)]
        set_from_poses(ka, s, rot, pos, omega, vel)
        if has_veh and self.mount is not None:
            s.body_pos[b], s.body_rot[b], s.body_vel[b], s.body_omega[b] = veh
        a = s.arrays()
        dynamics.kinematics(ka, a.qpos, a.qvel, a.body_pos, a.body_rot, a.body_vel,
                            a.body_omega, a.seg_qrel)

    # ------------------------------------------------------------------
    def cycle(self, dt, on_velocity=None, end_block=False, t_stop=math.inf):
        """One FE cycle t^n -> t^n + dt; the occupant steps in the last FE
        cycle of each block of ``subcycle`` cycles (docs/coupled.md, "Occupant
        sub-cycling"), without FE contacts in its first (`_begin_block`).
        ``end_block`` ends the block at this cycle (an output frame next);
        ``t_stop`` [s]: the next output frame or the end (blocks end there)."""
        s, ka, n = self.ost, self.ka, self.om.n_seg
        fe, fst = self.fe, self.fst
        first = self._k == 0
        if first:
            self._vehicle_kinematics()
            a = s.arrays()
            dynamics.kinematics(ka, a.qpos, a.qvel, a.body_pos, a.body_rot, a.body_vel,
                                a.body_omega, a.seg_qrel)      # segment poses at t^n
            self._account_occupant()
            self._t_block = fst.t
            self._blk_h = 0.0
            if self._start_scheme:
                self._begin_block(dt, t_stop)
            elif self.subcycle > 1 and fe is not None:   # only the contacts move the poses
                self._pose0 = (s.body_pos[:n].copy(), s.body_rot[:n].copy(),
                               s.body_vel[:n].copy(), s.body_omega[:n].copy())
        elif fe is not None:
            self._extrapolate(fst.t - self._t_block)
        if self._start_scheme:
            self._k += 1
            if end_block or self._k >= self._n_blk:
                self._k = 0
            self._fe_step(dt, on_velocity)
            return
        h_before = self._blk_h
        dt_blk = h_before + dt                   # exactly dt at ratio 1
        last = (end_block or self._k + 1 >= self.subcycle
                or dt_blk + dt > self.occ_cap * (1.0 + 1e-12))
        if fe is not None:
            fe.evaluate(fst.t, dt, fst.x, fst.v, s.body_pos, s.body_rot, s.body_vel, s.body_omega)
            fe.account_work(fst.dt_prev, fst.v, s.body_vel, s.body_omega)
        if last:
            self._occupant_step(dt_blk, h_before, dt)
            if self.mount is not None:
                self.f_nodes = self._f_mount_last
                self._f_mount_prev, self._f_mount_new = self._f_mount_new, self._f_mount_prev
            self._k = 0
        else:
            if fe is not None:
                accumulate_block(self._blk_hf, self._blk_hm, dt, fe.f_seg, fe.m_seg)
            if self.mount is not None:
                self.f_nodes = self._f_mount_prev
            self._blk_h = dt_blk
            self._k += 1
        self._fe_step(dt, on_velocity)

    def _begin_block(self, dt, t_stop):
        """Sub-cycled run without FE contacts: the occupant's step over the
        block starting now, from the state and vehicle at its start; the
        structure carries its load on the vehicle through the block.  (The
        block-end scheme, which FE contacts need for the block's mean
        contact force, gives the structure that load a block late, as an
        impulse in the block's last cycle: a delayed stiffness, which pumped
        the thesis sled's frame, hourglass energy 1 -> 57 J in 0.6 s at
        OCCSUB 8; docs/coupled.md, session 10.)  The block has ``subcycle``
        cycles, fewer at the occupant's step cap or before ``t_stop``.  The
        occupant keeps its own clock: a block the time loop ends early leaves
        it ahead (the next step is shorter, or skipped while the load holds),
        a step that grows within a block leaves it behind (the next step is
        longer, up to the cap, the rest carried on), so no impulse is lost."""
        fst = self.fst
        nb = min(self.subcycle, max(1, int(self.occ_cap * (1.0 + 1e-12) / dt)))
        if math.isfinite(t_stop):
            nb = min(nb, max(1, math.ceil((t_stop - fst.t) / dt - 0.5)))
        self._n_blk = nb
        if fst.cycle == 0:
            self._t_occ = fst.t
        h = min(fst.t + nb * dt - self._t_occ, self.occ_cap)
        if h <= 0.25 * dt:          # ahead already (a block ended early): the load holds
            return
        self._occupant_step(h, 0.0, dt)
        self._t_occ += h
        if self.mount is not None:
            self.f_nodes = self._f_mount_last       # = the new distribution (h_before 0)

    def _fe_step(self, dt, on_velocity):
        """The structure's cycle with the mount's and the FE contacts' loads,
        the interface work and the instruments."""
        fe, fst = self.fe, self.fst
        gather_loads(self.f_extra, self._mount_idx, self.f_nodes, *self._slaves)
        if on_velocity is not None or self.track_momentum:
            self.p_total = self.momentum()
        ins = self.instruments
        if ins is not None and ins.needs_velocity:
            ins.keep_velocity(fst.v, fst.dt_prev if fst.cycle else 0.0)
        step(self.sa_step, fst, dt, f_extra=self.f_extra, on_velocity=on_velocity,
             damping=self.ctl.damping)
        if self.mount is not None:
            self.interface_work += dt * _power(self.f_nodes, fst.v, self._mount_idx)
        if ins is not None and fe is not None:
            ins.record_fe(fst.t - dt, fst.belt_res, fe.f_contact, fe.interface_energy,
                          fst.v, dt)
        elif ins is not None:
            ins.record_fe(fst.t - dt, fst.belt_res, (), 0.0, fst.v, dt)

    def _extrapolate(self, tau):
        """Segment poses tau after the block start, moving with the block
        start's velocities (positions linear, rotations exp(tau omega) R)."""
        s = self.ost
        extrapolate_poses(float(tau), *self._pose0, s.body_pos, s.body_rot)

    def _occupant_step(self, dt_occ, h_before, dt):
        """The occupant's step over the block: state and vehicle at the block
        start, the block's mean contact force as its external load.  With a
        mount, its reaction goes to the nodes: ``_f_mount_new`` its
        distribution, ``_f_mount_last`` the loads of this cycle (step dt [s];
        the block's impulse is dt_occ f_new, its earlier cycles, h_before [s],
        carried ``_f_mount_prev``)."""
        s, ka, b, n = self.ost, self.ka, self.nv, self.om.n_seg
        fe, fst = self.fe, self.fst
        if self.subcycle > 1 and fe is not None:   # back from `_extrapolate` (velocities kept)
            s.body_pos[:n], s.body_rot[:n] = self._pose0[:2]
        if fe is not None:
            # the block's mean: f_last + sum_k h_k (f_k - f_last) / dt_occ
            block_mean_load(s.f_ext, s.m_ext, fe.f_seg, fe.m_seg, self._blk_hf, self._blk_hm,
                            self._blk_h, float(dt_occ))
        elif self.settle_damping:
            s.f_ext[:n] = 0.0
            s.m_ext[:n] = 0.0
        if self.settle_damping:
            self._occupant_drag()
        dynamics.step_euler(ka, s.arrays(), float(dt_occ), False)
        # check; the forces of this step (evaluated inside step_euler at the block start)
        # kept for the energy account; the load on the vehicle and the mount nodes
        ok, finite = after_occupant_step(
            n, 1e5, s.qpos, s.qvel, s.qacc, s.body_acc, self.account_energy, s.f_total,
            s.m_total, s.f_ext, s.m_ext, s.tau, self._occ_loads,
            b if self.mount is not None else -1, self._veh_fit,
            (self.force, self.moment_c, self.centroid),
            (self._f_mount_new, self._f_mount_prev, self._f_mount_last), float(h_before),
            float(dt))
        if not ok:
            check_state(ka, s, self.om.seg_name, max_accel=1e5)
            if not np.all(np.isfinite(s.qacc)):
                raise NumericalError(f"t = {fst.t:.6g} s: the occupant's accelerations are not "
                                     "finite")
        if self.account_energy:
            self._occ_prev = float(dt_occ)
        if self.instruments is not None:
            self.instruments.record_occupant(self._t_block, s.body_rot, s.body_acc)
        if not finite:
            raise NumericalError(f"t = {fst.t:.6g} s: the occupant's load on the vehicle is "
                                 "not finite")

    def _account_occupant(self):
        """Work of the occupant's forces over its last step (call with the
        kinematics at the new block start): applied forces and moments
        (contacts, belts, the FE contacts' reactions) and joint forces, each
        with the step's mean velocity (v^n + v^{n+1}) / 2 (semi-implicit
        Euler); the FE contacts' share separately.  With the account on, the
        velocities now are kept as the next step's start (`keep_velocities`:
        nothing changes them before the step, `_extrapolate` moves only poses)."""
        h = self._occ_prev
        self._occ_prev = None
        keep = self.account_energy
        if h is None and not keep:
            return
        s = self.ost
        applied, fe, joint = occupant_work(self.om.n_seg, 0.0 if h is None else h,
                                           *self._occ_loads, self._occ_v0, self._occ_w0,
                                           self._occ_qv0, s.body_vel, s.body_omega, s.qvel, keep)
        if h is None:
            return
        self.occ_work_applied += applied
        self.occ_work_fe += fe
        self.occ_work_joint += joint

    def _occupant_drag(self):
        """Settling: mass-proportional drag -alpha m v, -alpha I omega on
        every segment (added to f_ext, m_ext)."""
        s, ka, n, al = self.ost, self.ka, self.om.n_seg, self.settle_damping
        s.f_ext[:n] -= al * ka.seg_mass[:n, None] * s.body_vel[:n]
        for k in range(n):
            r = s.body_rot[k]
            s.m_ext[k] -= al * (r @ (ka.seg_inertia[k] @ (r.T @ s.body_omega[k])))

    # ------------------------------------------------------------------
    def _reset_energy(self):
        """Start the occupant's and the system's energy accounts here."""
        self.occ_work_applied = 0.0      # J, applied forces on the segments (incl. FE contacts)
        self.occ_work_fe = 0.0           # J, the FE contacts' reactions' share of it
        self.occ_work_joint = 0.0        # J, generalised joint forces
        self._occ_prev = None
        self._occ_e0 = None

    def occupant_potential(self):
        """J: -sum m g . x of the segments' CGs (gravity's potential)."""
        s, ka, n = self.ost, self.ka, self.om.n_seg
        return -float(np.sum(ka.seg_mass[:n] * (s.body_pos[:n] @ np.asarray(ka.gravity, float))))

    def system_energy(self, e_fe):
        """Energy balance of structure + occupant + contacts + mount (J) at
        the output point (structure at the FE velocity point, occupant at the
        start of its current step).  ``e_fe``: `energies` of the structure.
        Returns a dict: ``occupant_internal`` = -(work of the joints, the
        occupant's own contacts and belts: the applied forces less the FE
        contacts' reactions), ``contact`` the FE contacts' interface energy,
        ``mount`` = -(work of the mount's nodal forces), ``input`` the
        structure's initial kinetic energy and the work of its own loads
        (external work less the occupant's forces on it), ``total`` and
        ``error`` = (total - input - occupant initial) / scale."""
        fe = self.fe
        ke, pe = self.occupant_kinetic(), self.occupant_potential()
        if self._occ_e0 is None:
            self._occ_e0 = ke + pe
            self._sys_scale = 0.0
        e_int = -(self.occ_work_joint + self.occ_work_applied - self.occ_work_fe)
        e_c = -(fe.work_fe + self.occ_work_fe) if fe is not None else 0.0
        w_fe_occ = (fe.work_fe if fe is not None else 0.0) + self.interface_work
        e_m = -self.interface_work
        fe_total = e_fe["total"]
        w_in = (self.fst.ke0 or 0.0) + e_fe["external_work"] - w_fe_occ
        total = fe_total + ke + pe + e_int + e_c + e_m
        ref = w_in + self._occ_e0
        self._sys_scale = max(self._sys_scale, abs(fe_total), abs(ke), abs(pe - self._occ_e0 + ke),
                              abs(e_int), abs(e_c), abs(e_m), abs(w_in))
        err = (total - ref) / self._sys_scale if self._sys_scale > ENERGY_FLOOR else 0.0
        return dict(total=total, input=ref, error=err, occupant_kinetic=ke,
                    occupant_potential=pe, occupant_internal=e_int, contact=e_c, mount=e_m,
                    structure=fe_total, scale=self._sys_scale)

    # ------------------------------------------------------------------
    def momentum(self):
        """P_FE(v^{n-1/2}) + p_occ(v^n) [N s] at the current cycle (before the
        FE velocity update): free nodes' masses, rigid bodies' masses and
        centre velocities, the segments' masses and CG velocities."""
        sa, fst, n = self.sa, self.fst, self.om.n_seg
        return momentum(self._free_mass, fst.v, sa.rb_mass, fst.rb_v, self.ka.seg_mass[:n],
                        self.ost.body_vel[:n])

    def occupant_kinetic(self):
        s, ka, n = self.ost, self.ka, self.om.n_seg
        e = 0.5 * float(np.sum(ka.seg_mass[:n] * np.einsum("ij,ij->i", s.body_vel[:n],
                                                           s.body_vel[:n])))
        for k in range(n):
            wl = s.body_rot[k].T @ s.body_omega[k]
            e += 0.5 * float(wl @ ka.seg_inertia[k] @ wl)
        return e

    def contact_dt(self):
        """(dt [s], what): the FE contacts' stable step times STEPFCT (inf
        without contacts)."""
        if self.fe is None:
            return math.inf, "none"
        dt, what = self.fe.stable_dt(self.ka.seg_mass)
        return dt * (self.ctl.step_factor or 0.9), what

    def _contact_parts(self):
        if self.fe is None:
            return math.inf, math.inf
        f = self.ctl.step_factor or 0.9
        node, _, seg, _ = self.fe.stable_dt_parts(self.ka.seg_mass)
        return node * f, seg * f

    def _fe_cap(self):
        """Cap of the FE step [s]: in lockstep every contact limit (the
        occupant moves at the FE step), sub-cycled the slave nodes' only."""
        return self.contact_dt()[0] if self.subcycle == 1 else self._contact_parts()[0]

    def _occupant_cap(self):
        """Cap of the occupant's step [s] from the contacts: the master
        segments' limit (lockstep: every limit, as the FE step)."""
        return self.contact_dt()[0] if self.subcycle == 1 else self._contact_parts()[1]

    def kinetic_energy(self):
        """J: the structure's kinetic energy at v^{n-1/2} (free nodes and
        rigid bodies) + the occupant's at v^n."""
        return self.structure_kinetic() + self.occupant_kinetic()

    def structure_kinetic(self):
        """J: the structure's kinetic energy at v^{n-1/2} (free nodes, rigid bodies)."""
        sa, fst = self.sa, self.fst
        free = np.ones(sa.n_node, bool)
        free[sa.rb_node] = False
        e = 0.5 * float(np.sum(sa.node_mass[free] * np.einsum("ij,ij->i", fst.v[free],
                                                               fst.v[free])))
        for k in range(len(sa.rb_mass)):
            e += 0.5 * sa.rb_mass[k] * float(fst.rb_v[k] @ fst.rb_v[k])
        return e

    def settle(self, ke_tol, max_time=1.0, damping=0.0, min_time=0.02, hold=None,
               release=0.02, window=0.05, log_fn=None, lock_joints=True):
        """Settling phase before the event: the structure under its gravity
        only (transient loads and enforced motions removed: enforced dofs are
        held), FE and occupant at rest, contacts on.  Three stages:

        1. damped: mass-proportional damping ``damping`` [1/s] on the
           structure and as a drag on the segments, until the total kinetic
           energy stays below ``ke_tol`` [J] for ``hold`` s (default
           ``window``; after ``min_time``), at most ``max_time``.  The hold
           must outlast the kinetic energy's period in the slowest mode:
           the seated body rocks on its seat at ~7.7 Hz (KE period 65 ms),
           and with a 10 ms hold the stage ended in a trough of that
           oscillation with ~1 mJ still in it, which came back in the
           window (docs/coupled.md, "Session 6");
        2. release: the damping ramps linearly to 0 over ``release`` s (a
           drag left on would carry part of the weight of a body still
           sinking);
        3. measure: ``window`` s undamped; the support (FE contacts and
           vehicle planes along gravity) is averaged over it: its mean equals
           the weight up to the occupant's momentum change over the window
           divided by its length, so it is a real equilibrium check once the
           kinetic energy is small.  Converged: the kinetic energy stays
           below ``ke_tol`` all through the window.

        ``lock_joints`` (default): every joint of the occupant is locked
        through all three stages (`_lock_joints`: ATB's joint lock, a stiff
        spring-damper holding the placed relative pose, never released by
        torque), so the occupant settles as one rigid body, the way a dummy
        is seated in MADYMO / LS-DYNA pre-simulations.  The B.4 joints are
        free between their stops (k1 = 0 in driver_fe.ain): unlocked, the
        seated posture is a mechanism with no static equilibrium short of
        the stops (docs/coupled.md, "Session 6").  At the end the locks
        return to the B.3 lock state of the event; the report gives the
        torque each lock held (``lock_torque``, N m), which the event
        starts without.

        Then the event starts from that state: time, cycle counters and
        energy accounts restart at 0, the FE gets its TIC velocities added
        and the occupant (if its initial velocity is vehicle-relative) the
        FE's rigid velocity field of them.  Returns a report (time, kinetic
        energy, support vs weight, penetrations, acceleration spikes)."""
        import dataclasses
        sa, fst, ctl = self.sa, self.fst, self.ctl
        e0 = np.zeros(0, np.int64)
        self.sa_step = dataclasses.replace(
            sa, load_node=e0, load_comp=e0, load_val=np.zeros(0), load_table=e0,
            load_delay=np.zeros(0), enf_node=e0, enf_comp=e0, enf_type=e0,
            enf_scale=np.zeros(0), enf_table=e0, enf_delay=np.zeros(0))
        v0_fe = fst.v.copy()
        for a in (fst.v, fst.w, fst.rb_v, fst.rb_w):
            a[:] = 0.0
        n = self.om.n_seg
        s = self.ost
        self._set_occupant(s.body_rot[:n].copy(), s.body_pos[:n].copy(), np.zeros((n, 3)),
                           np.zeros((n, 3)))
        ka_event, lock_event = self.ka, s.joint_lock & 7
        if lock_joints:
            self._lock_joints()
        damping_event = ctl.damping
        max_step = min(ctl.max_step or math.inf, self.occupant_dt, self._fe_cap())
        self.occ_cap = min(self.occupant_dt, self._occupant_cap())
        g = np.asarray(self.ka.gravity, float)
        gn = float(np.linalg.norm(g))
        ghat = g / gn if gn > 0 else np.array([0.0, 0.0, 1.0])
        hold = window if hold is None else hold
        quiet_since, stage, t_stage = None, 0, 0.0
        p_a = np.zeros(3)
        sup_int = win_t = ke_win = ke_occ_win = 0.0
        pen_max = 0.0
        ke = self.kinetic_energy()
        try:
            while True:
                if stage == 0:
                    alpha = damping
                elif stage == 1:
                    alpha = damping * max(0.0, 1.0 - (fst.t - t_stage) / release)
                else:
                    alpha = 0.0
                ctl.damping = alpha
                self.settle_damping = alpha
                dt, _, _, _ = stable_dt(self.sa_step, fst, ctl)
                dt = min(dt, max_step)
                self.cycle(dt, end_block=stage == 2 and fst.t + dt >= t_stage + window,
                           t_stop=t_stage + window if stage == 2 else math.inf)
                ke_occ = self.occupant_kinetic()
                ke = self.structure_kinetic() + ke_occ
                if self.fe is not None and len(self.fe.pen):
                    pen_max = max(pen_max, float(self.fe.pen.max()))
                if stage == 0:
                    if fst.t >= min_time and ke < ke_tol:
                        quiet_since = fst.t if quiet_since is None else quiet_since
                        if fst.t - quiet_since >= hold:
                            stage, t_stage = 1, fst.t
                    else:
                        quiet_since = None
                    if fst.t >= max_time and stage == 0:
                        if log_fn:
                            log_fn(f"settling: the damped stage stopped at {fst.t:.4g} s with "
                                   f"kinetic energy {ke:.4g} J (threshold {ke_tol:g} J)")
                        stage, t_stage = 1, fst.t
                elif stage == 1 and fst.t - t_stage >= release and self._k == 0:
                    stage, t_stage = 2, fst.t
                    p_a = self._occupant_momentum_now()
                elif stage == 2:
                    sup_int += dt * float(self._support() @ ghat)
                    win_t += dt
                    ke_win = max(ke_win, ke)
                    ke_occ_win = max(ke_occ_win, ke_occ)
                    if fst.t - t_stage >= window * (1.0 - 1e-9) and self._k == 0:
                        break
        finally:
            ctl.damping = damping_event
            self.settle_damping = 0.0
            self.sa_step = sa
            held = np.linalg.norm(s.joint_torque, axis=1)
            self.ka = ka_event
            s.joint_lock[:] = lock_event     # the event's locks capture the settled pose
        report = self.settle_report()
        weight = report["weight"]
        sup_mean = sup_int / win_t if win_t > 0 else math.nan
        # momentum over the window: mean support = W - dp/T if nothing else holds the occupant
        dp = float((self._occupant_momentum_now() - p_a) @ ghat) if win_t > 0 else math.nan
        balance = (sup_mean - (weight - dp / win_t)) / weight if win_t > 0 else math.nan
        report.update(time=fst.t, cycles=fst.cycle, kinetic_energy=ke, threshold=ke_tol,
                      window_kinetic_energy_max=ke_win, window_s=win_t,
                      window_occupant_kinetic_energy_max=ke_occ_win,
                      support_mean=sup_mean,
                      support_ratio_mean=sup_mean / weight if weight > 0 else math.nan,
                      window_momentum_change=dp, support_momentum_residual=balance,
                      max_penetration_settling=pen_max,
                      converged=bool(ke_win < ke_tol), joints_locked=bool(lock_joints))
        if lock_joints:
            report["lock_torque"] = {nm.strip(): float(t) for nm, t in
                                     zip(self.om.joint_name, held)} if len(held) else {}
        if self.instruments is not None:
            report["acceleration_spikes"] = self._spikes()
            self.instruments.clear()
        # the FE contacts on at the end of settling stay on from t = 0 of the event: its
        # clock restarts, and their TSTART (the thesis' 0.1 ms, meant for an unsettled
        # start) would otherwise take the settled occupant's seat away for that long
        if self.fe is not None:
            on = (self.fe.tstart <= fst.t) & (self.fe.tend >= fst.t)
            self.fe.tstart = np.where(on, np.minimum(self.fe.tstart, 0.0), self.fe.tstart)
        # restart the clocks and the energy accounts at the settled state
        fst.t, fst.cycle, fst.dt_prev, fst.enf_t0 = 0.0, 0, 0.0, 0.0
        fst.w_int = fst.w_ext = fst.w_damp = fst.e_hg = fst.e_belt_damp = 0.0
        fst.ke0, fst.e_scale = None, 0.0
        fresh = init_state(sa)
        fst.v += fresh.v
        fst.w += fresh.w
        fst.rb_v += fresh.rb_v
        fst.rb_w += fresh.rb_w
        s.time[0] = 0.0
        o, vo, w = self._rigid_fe_velocity(v0_fe)
        vel, omega = s.body_vel[:n].copy(), s.body_omega[:n].copy()
        if len(self.om.init_root_ref) and self.om.init_root_ref[0, 0] == 0:
            vel = vel + vo + np.cross(w, s.body_pos[:n] - o)
            omega = omega + w
        self._set_occupant(s.body_rot[:n].copy(), s.body_pos[:n].copy(), omega, vel)
        self._n_samples = 0
        self._veh_filter = None
        self.interface_work = 0.0
        self._reset_energy()
        self._k = 0
        self._f_mount_prev[:] = 0.0
        if self.fe is not None:
            self.fe.work_fe = self.fe.work_occ = 0.0
            self.fe._prev = None
        self.settled = report
        return report

    def _lock_joints(self):
        """Lock every joint (settling): ``self.ka`` becomes a copy whose
        joints are all lockable with no unlocking torque (B.5 field 4 = 0:
        never released), and every joint (every axis of an Euler joint) is
        set locked with its pose still to be captured, so the first
        evaluation holds the current pose (`dynamics.joint_forces`)."""
        ka, s = self.ka, self.ost
        self.ka = ka._replace(joint_lockable=np.ones_like(ka.joint_lockable),
                              joint_lock_torque=np.zeros_like(ka.joint_lock_torque))
        nj = s.joint_lock.shape[0]
        s.joint_lock[:] = np.where(np.asarray(ka.joint_euler[:nj]) == 1, 7, 1)

    def _occupant_momentum_now(self):
        """(3,) N s: the occupant's momentum at its current state (kinematics
        of q, v now; at a block start)."""
        s, ka, n = self.ost, self.ka, self.om.n_seg
        a = s.arrays()
        dynamics.kinematics(ka, a.qpos, a.qvel, a.body_pos, a.body_rot, a.body_vel,
                            a.body_omega, a.seg_qrel)
        return (ka.seg_mass[:n, None] * s.body_vel[:n]).sum(axis=0)

    def _support(self):
        """(3,) N: the FE contacts' force on the structure + the occupant's
        load on the vehicle (both = what holds the occupant up)."""
        fe_f = self.fe.f_contact.sum(axis=0) if self.fe is not None else np.zeros(3)
        return fe_f + (self.force if self.mount is not None else 0.0)

    def _spikes(self):
        """Per accelerometer: the raw resultant peak over the CFC 180 peak
        of the settling phase (the thesis' spike problem: > 3 is a spike)."""
        from ..cfc import cfc_filter
        ins = self.instruments
        t, a = ins.raw_acceleration()
        out = {}
        if len(t) < 16:
            return out
        h = float(np.median(np.diff(t)))
        tu = np.arange(t[0], t[-1] + 0.5 * h, h)
        for k, (label, _, name) in enumerate(ins.accel):
            au = np.column_stack([np.interp(tu, t, a[:, k, j]) for j in range(3)])
            raw = float(np.linalg.norm(a[:, k], axis=1).max())
            filt = float(np.linalg.norm(cfc_filter(au, h, 180), axis=1).max())
            out[label] = dict(segment=name, raw_peak=raw, cfc180_peak=filt,
                              ratio=raw / filt if filt > 0 else math.inf)
        return out

    def settle_report(self):
        """The occupant's support now: the FE contacts' force on the
        structure (per contact and total), the vehicle load through the
        mount, against the occupant's weight (N, along gravity)."""
        ka, n = self.ka, self.om.n_seg
        g = np.asarray(ka.gravity, float)
        gn = float(np.linalg.norm(g))
        weight = float(ka.seg_mass[:n].sum()) * gn
        ghat = g / gn if gn > 0 else np.array([0.0, 0.0, 1.0])
        fe_f = self.fe.f_contact.sum(axis=0) if self.fe is not None else np.zeros(3)
        veh = self.force if self.mount is not None else np.zeros(3)
        rep = dict(weight=weight, contact_force=fe_f.tolist(),
                   contact_force_along_gravity=float(fe_f @ ghat),
                   vehicle_force_along_gravity=float(veh @ ghat),
                   support_ratio=float((fe_f + veh) @ ghat) / weight if weight > 0 else math.nan)
        if self.fe is not None:
            fe = self.fe
            rep.update(per_contact={int(i): fe.f_contact[c].tolist() for c, i in enumerate(fe.ids)},
                       max_penetration=float(fe.pen.max()) if len(fe.pen) else 0.0,
                       released_nodes=int(np.sum(fe.active == 0)), touching=int(fe.n_touch))
        return rep

    def run(self, output=None, progress=None, log_fn=None):
        """Integrate to ``ctl.end_time``; ``output(self, energies)`` at t = 0,
        every ``ctl.output_dt`` and at the end (at the FE velocity point of
        the cycle: structure at t^n, occupant at t^n).  The time loop is the
        structure's (`explicit.solver.run`) with `cycle` as its cycle.
        Returns a summary."""
        sa, fst, ctl = self.sa, self.fst, self.ctl
        ctl.max_step = min(ctl.max_step or math.inf, self.occupant_dt, self._fe_cap())
        self.occ_cap = min(self.occupant_dt, self._occupant_cap())
        dt_c, what_c = self.contact_dt()

        def on_output(sa_, st_, e):
            if output is not None:
                output(self, e)

        summary = run_structure_loop(
            sa, fst, ctl, output=on_output, progress=progress, log=log_fn, cycle=self.cycle,
            dt_cap=self.occupant_dt, label="structure energy balance",
            cause="an instability (time step too large for a stiff element or for the "
                  "occupant's contacts on the mount nodes)",
            log_extra=f", coupled (occupant cap {self.occupant_dt:.3g} s)")
        summary.update(dt_contact=dt_c, contact_controlling=what_c, subcycle=self.subcycle)
        return summary


def belt_friction_notes(cr):
    """Warnings for FE belts in friction contact above STEPFCT 0.5: the
    friction, evaluated at v^{n-1/2}, fed the belt's odd-even mode at 0.9
    (docs/coupled.md, "Belt friction at STEPFCT 0.9 chatters")."""
    fe, sa = cr.fe, cr.sa
    factor = cr.ctl.step_factor or 0.9
    if not len(sa.belt_id) or factor <= 0.5:
        return []
    belt_nodes = np.unique(sa.belt_conn)
    out = []
    for c in range(fe.n_contact):
        nodes = fe.slave_node[fe.slave_ptr[c]:fe.slave_ptr[c + 1]]
        if max(fe.mu_s[c], fe.mu_k[c]) > 0 and np.isin(nodes, belt_nodes).any():
            out.append(f"{fe.where[c]}: belt nodes in friction contact with STEPFCT {factor:g}: "
                       "FE belts sliding with friction chatter above STEPFCT 0.5 (an odd-even "
                       "mode fed by the explicit friction); use PARAM,STEPFCT,0.5")
    return out


def settle_line(rep):
    """One line: the settled support against the weight."""
    return (f"settled in {rep['time']:.4g} s ({rep['cycles']} cycles): support "
            f"{rep['support_mean']:.1f} N = {rep['support_ratio_mean']:.4f} x the occupant's "
            f"weight {rep['weight']:.1f} N (mean over the last {1e3 * rep['window_s']:.3g} ms, "
            f"undamped; at the end FE contacts {rep['contact_force_along_gravity']:.1f} N, "
            f"vehicle planes {rep['vehicle_force_along_gravity']:.1f} N); deepest node "
            f"{1e3 * rep.get('max_penetration_settling', 0.0):.2f} mm" + _lock_note(rep))


def _lock_note(rep):
    """'; joints locked while settling (...)' for `settle_line`, or ''."""
    held = rep.get("lock_torque") or {}
    if not rep.get("joints_locked"):
        return "; joints free while settling"
    if not held:
        return "; joints locked while settling"
    name = max(held, key=held.get)
    return (f"; joints locked while settling, released for the event (largest lock torque "
            f"{held[name]:.3g} N m at {name})")


def write_instruments(w, ins, dt_out, t_end):
    """The instrument channels (`Instruments.channels`) into ``instrument/*``
    of the writer ``w`` (its own time axis) and HIC / 3 ms attributes."""
    ch = ins.channels(dt_out, t_end)
    if not ch:
        return
    t = next(iter(ch.values()))[0]
    n = min(len(v[0]) for v in ch.values())
    t = t[:n]
    w.write_static("instrument/time", t, units="s", scale=True,
                   attrs={"long_name": f"instrument sample times, every {dt_out:g} s, low-passed "
                                       "at the solver step before decimation (no aliasing)"})
    if "acceleration" in ch:
        w.write_static("instrument/accelerometer_name", np.array([lab.encode() for lab, _, _ in
                                                                  ins.accel]), units="1")
        w.write_static("instrument/acceleration", ch["acceleration"][1][:n], units="m/s^2",
                       dims=("instrument/time", "accelerometer"), components="xyz",
                       attrs={"long_name": "CG acceleration in segment axes with gravity "
                                           "included (accelerometer reading: R^T (a - g))",
                              "segments": [nm for _, _, nm in ins.accel]})
    if "belt_force" in ch:
        w.write_static("instrument/loadcell_id", ins.cell_id, units="1", scale=True)
        w.write_static("instrument/belt_force", ch["belt_force"][1][:n], units="N",
                       dims=("instrument/time", "instrument/loadcell_id"),
                       attrs={"long_name": "tension of the PARAM,LOADCELL belt elements"})
    if "node_acceleration" in ch:
        w.write_static("instrument/node_id", ins.node_id, units="1", scale=True)
        w.write_static("instrument/node_acceleration", ch["node_acceleration"][1][:n],
                       units="m/s^2", dims=("instrument/time", "instrument/node_id"),
                       components="xyz",
                       attrs={"long_name": "acceleration of the PARAM,ACCGRID nodes "
                                           "(kinematic, as /node/acceleration), every FE cycle"})
    if "contact_force" in ch:
        w.write_static("instrument/contact_force", ch["contact_force"][1][:n], units="N",
                       dims=("instrument/time", "contact"), components="xyz",
                       attrs={"long_name": "force of each CONTACT on the FE nodes"})
        w.write_static("instrument/contact_energy", ch["contact_energy"][1][:n], units="J",
                       dims=("instrument/time",))
    inj = ins.injury({k: (v[0][:n], v[1][:n]) for k, v in ch.items()})
    for k, v in inj.items():
        w.set_attr(k, v)
    if "hic15" in inj:
        w.set_attr("hic_basis", f"instrument channel every {dt_out * 1e3:g} ms, CFC 1000, "
                                "gravity included")


def _occsub(model):
    return integer_param(model, "OCCSUB", "an integer >= 1 (FE cycles per occupant step)")[0]


def _end_time(model, om, end_time):
    if end_time is not None or case_value(model, "ENDTIME") is not None:
        return end_time
    t = om.dt_output * om.n_output_steps
    if not t > 0:
        raise InputError(f"{model.path}: no end time: give case control ENDTIME = t, "
                         "the occupant's A.4 output steps, or --end-time")
    return t


def _settle_options(model, settle):
    """(ke_tol [J], max_time [s], damping [1/s], window [s], lock_joints)
    from --settle / PARAM,SETTLE,KE,TMAX,DAMP,WINDOW,LOCK, or None.  LOCK
    1 (default) locks the occupant's joints while settling, 0 leaves them
    free (`CoupledRun.settle`)."""
    vals = model.param("SETTLE") if "SETTLE" in model.params else None
    if settle is None and vals is None:
        return None
    where = next((f"{r.card.file}:{r.card.line}" for r in model.data.records.get("PARAM", [])
                  if r["N"] == "SETTLE"), str(model.path)) if model.data else str(model.path)
    raw = tuple(model.params.get("SETTLE", ())) if vals is not None else ()
    opts = [None, 1.0, 0.0, 0.05]
    for k, v in enumerate(raw[:4]):
        if v is None:
            continue
        if not isinstance(v, (int, float)) or v < 0:
            raise InputError(f"{where}: PARAM,SETTLE field {k + 3} "
                             f"({('KE', 'TMAX', 'DAMP', 'WINDOW')[k]}): expected a number >= 0, found {v!r}")
        opts[k] = float(v)
    lock = raw[4] if len(raw) > 4 and raw[4] is not None else 1
    if lock not in (0, 1):
        raise InputError(f"{where}: PARAM,SETTLE field 7 (LOCK): expected 1 (lock the occupant's "
                         f"joints while settling) or 0 (leave them free), found {lock!r}")
    if settle is not None:
        opts[0] = float(settle)
    if opts[0] is None or not opts[0] > 0:
        raise InputError(f"{where}: PARAM,SETTLE needs KE > 0 (the kinetic-energy threshold, J)")
    return tuple(opts) + (bool(lock),)


def run_coupled(deck_path, ain_path, out_path=None, end_time=None, progress=None,
                output_dt=None, command=None, occupant_dt=5e-5, units=None, out_dir=None,
                overwrite=False, on_writer=None, settle=None, subcycle=1, instrument_dt=None,
                dt2ms=None, dt2ms_limit=None):
    """Coupled run of the structure ``deck_path`` carrying the occupant
    ``ain_path``; writes ``<deck stem>.h5`` in ``out_dir`` (default: the
    working directory) with its XDMF (structure series as `bajadyn run
    deck`, occupant series as `bajadyn run ain`, plus ``coupled/*`` and
    ``energy/occupant_kinetic``, ``energy/interface_work``); returns its Path.
    ``occupant_dt`` [s] caps the lockstep step; ``units``, ``overwrite``,
    ``on_writer`` as in `bajadyn.explicit.command.run_structure`;
    ``subcycle`` N: FE cycles per occupant step (1: lockstep);
    ``instrument_dt`` [s]: the instrument channels' interval (default
    0.1 ms, `bajadyn.coupled.instruments`); ``dt2ms`` [s] / ``dt2ms_limit``
    override PARAM,DT2MS / DT2MSLIM (structure mass scaling, `prepare`)."""
    from ..model.build import build_model
    from ..model.validate import require_solution

    deck_path, ain_path = Path(deck_path), Path(ain_path)
    for p in (deck_path, ain_path):
        if not p.is_file():
            raise InputError(f"coupled run: {p}: no such file")
    model = build_model(deck_path, units=units)
    require_solution(model, "transient")
    ignored = ignored_warning(model.notes)
    if ignored:
        log.warning(ignored)
    if model.param("ATBVEH") is None and "ATBVEH" not in model.params \
            and not len(model.contact_id):
        raise InputError(REFUSAL)
    settle_opts = _settle_options(model, settle)
    om = build_occupant_model(read_ain(ain_path))
    ctl = controls_from_model(model, _end_time(model, om, end_time))
    if output_dt:
        ctl.output_dt = output_dt
    if not ctl.output_dt and om.dt_output:
        ctl.output_dt = om.dt_output
    rs, rcap = rotary_scale_from_model(model)
    announce_compile(dynamics.step_euler, *STRUCTURE_KERNELS, what="the structure and occupant kernels")
    if "OCCSUB" in model.params and subcycle == 1:
        subcycle = _occsub(model)
    cr = CoupledRun(model, om, ctl, hourglass=hourglass_from_model(model), rotary_scale=rs,
                    rotary_max=rcap, occupant_dt=occupant_dt, subcycle=subcycle,
                    mass_scaling=mass_scaling_from_model(model, dt2ms, dt2ms_limit))
    if cr.sa.mass_scaling:
        log.info(cr.sa.mass_scaling["message"])
    cr.instruments = Instruments(om, cr.ka, model, cr.sa, len(model.contact_id))
    inst_dt = float(instrument_dt or DEFAULT_INSTRUMENT_DT)
    pulse_note = ("the occupant file's C-card vehicle pulse / initial velocity are NOT applied in "
                  "the coupled run: the structure's loads and initial velocities drive the vehicle")
    if cr.pulse_ignored:
        log.warning(pulse_note)
    for f, line, msg in model.notes:
        if str(msg).startswith("warning: CONTACT"):
            log.warning(f"{f}:{line}: {msg[len('warning: '):]}")
    if cr.fe is not None:
        for msg in cr.fe.notes + belt_friction_notes(cr):
            log.warning(msg)
    settled = None
    if settle_opts is not None:
        ke, tmax, damp, window, lock = settle_opts
        log.info(f"settling: gravity only, contacts on, damping {damp:g} 1/s, "
                 f"{'the occupant joints locked' if lock else 'the occupant joints free'}, until "
                 f"the kinetic energy < {ke:g} J for {window:g} s (at most {tmax:g} s), then "
                 f"released and measured over {window:g} s undamped")
        settled = cr.settle(ke, max_time=tmax, damping=damp, window=window, log_fn=log.warning,
                            lock_joints=lock)
        log.info(settle_line(settled))
        if not settled["converged"]:
            log.warning(f"settling did not converge: the kinetic energy reached "
                        f"{settled['window_kinetic_energy_max']:.3g} J in the undamped window "
                        f"(threshold {ke:g} J; the occupant's own "
                        f"{settled['window_occupant_kinetic_energy_max']:.3g} J)")
    sa = cr.sa
    onodes = output_nodes(model)
    sel = np.arange(sa.n_node, dtype=np.int64) if onodes is None else np.asarray(onodes, np.int64)
    out = Path(out_path) if out_path else default_output(deck_path, ".h5", out_dir)
    attrs = {"solver": "bajadyn.coupled (explicit FE + ATB occupant, lockstep)", "units": "SI",
             "deck_units": model.units, "end_time_s": ctl.end_time, "step_factor": ctl.step_factor,
             "notes": list(sa.notes),
             "mount_set": int(cr.mount.set_id) if cr.mount is not None else -1,
             "mount_grids": [int(g) for g in sa.node_id[cr.mount.idx]] if cr.mount is not None
             else [],
             "fe_contacts": [int(i) for i in model.contact_id],
             "vehicle_pulse": pulse_note if cr.pulse_ignored else "none in the occupant file",
             "occupant_integrator": "semi-implicit Euler at the FE step" if cr.subcycle == 1
             else f"semi-implicit Euler every {cr.subcycle} FE cycles (sub-cycled)",
             "subcycle": int(cr.subcycle), "instrument_dt": inst_dt,
             "orientation_convention": "quaternion (w, x, y, z), segment axes -> inertial "
                                       "(= FE basic) axes",
             "rotary_scaling": dict(sa.rotary) if sa.rotary else {"mode": "none", "n_scaled": 0},
             "mass_scaling": mass_scaling_attr(sa)}
    cmd = command
    with ResultsWriter(out, attrs, inputs=[deck_path, ain_path], command=cmd,
                       overwrite=overwrite) as w:
        write_mesh(w, model, sa, sel)
        declare_structure_series(w, sa, sel)
        on_frame = occupant_frame_writer(w, cr.om, step_of=lambda: cr.fst.cycle)
        on_frame.declare(cr.ost)
        w.series("coupled/vehicle_force", (3,), units="N", dtype="f8", components="xyz",
                 long_name="occupant's load on the vehicle = sum of the mount's nodal forces")
        w.series("coupled/vehicle_moment", (3,), units="N m", dtype="f8", components="xyz",
                 long_name="occupant's moment on the vehicle about the mount centroid")
        w.series("coupled/momentum", (3,), units="N s", dtype="f8", components="xyz",
                 long_name="P_FE(v^{n-1/2}) + p_occupant(v^n), conserved by the scheme")
        w.series("energy/occupant_kinetic", (), units="J", dtype="f8")
        n_c = len(model.contact_id)
        if n_c:
            w.series("coupled/contact_force", (n_c, 3), units="N", dtype="f8", components="xyz",
                     long_name="force of each CONTACT on the FE nodes (fe_contacts order)")
            w.series("energy/contact", (), units="J", dtype="f8",
                     long_name="stored + dissipated in the FE contacts = -(work on FE + occupant)")
        w.series("energy/interface_work", (), units="J", dtype="f8",
                 long_name="work of the occupant's nodal forces on the structure")
        for name, ln in (("system_total", "structure + occupant + contacts + mount energy"),
                         ("system_input", "initial energies + work of the structure's own loads"),
                         ("occupant_potential", "gravity's potential of the segments, -sum m g.x"),
                         ("occupant_internal", "stored in / dissipated by the occupant's joints, "
                                               "contacts and belts")):
            w.series(f"energy/{name}", (), units="J", dtype="f8", long_name=ln)
        w.series("energy/system_error", (), units="1", dtype="f8",
                 long_name="(system_total - system_input) / largest energy term")

        def output(cr_, e):
            vals = structure_frame(cr_.sa, cr_.fst, e, sel)
            vals.update({"coupled/vehicle_force": cr_.force, "coupled/vehicle_moment": cr_.moment_c,
                         "coupled/momentum": cr_.p_total,
                         "energy/occupant_kinetic": cr_.occupant_kinetic(),
                         "energy/interface_work": cr_.interface_work})
            se = cr_.system_energy(e)
            vals.update({"energy/system_total": se["total"], "energy/system_input": se["input"],
                         "energy/system_error": se["error"],
                         "energy/occupant_potential": se["occupant_potential"],
                         "energy/occupant_internal": se["occupant_internal"]})
            if cr_.fe is not None:
                vals.update({"coupled/contact_force": cr_.fe.f_contact,
                             "energy/contact": cr_.fe.interface_energy})
            on_frame(cr_.fst.t, cr_.ost, extra=vals)

        try:
            summary = cr.run(output=output, progress=progress, log_fn=log.info)
        except BaseException:
            # a stopped run (numerical stop, crash, Ctrl-C) keeps the channels recorded
            # so far in its incomplete file, up to the last raw sample
            try:
                write_instruments(w, cr.instruments, inst_dt, None)
            except Exception as exc:  # noqa: BLE001  never hide the run's own error
                log.warning("the instrument channels of the stopped run were not written: %s",
                            exc)
            raise
        for k in ("dt_initial", "dt_element", "min_step", "cycles", "wall_time"):
            w.set_attr(k, summary[k])
        w.set_attr("controlling_element", summary["controlling"])
        w.set_attr("final_energy", {k: float(v) for k, v in summary["energies"].items()})
        w.set_attr("not_used", list(om.not_used))
        w.set_attr("dt_contact", summary["dt_contact"])
        w.set_attr("wall_per_cycle", summary["wall_per_cycle"])
        if settled is not None:
            w.set_attr("settling", settled)
        write_instruments(w, cr.instruments, inst_dt, ctl.end_time)
    if on_writer is not None:
        on_writer(w)
    return w.final_path
