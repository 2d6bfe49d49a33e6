"""Sled-test instrument channels of a coupled run (issue 14 item 5).

Recorded at the solver's own rate, written filtered and decimated:

* accelerometers: the head, chest and pelvis segments' CG accelerations in
  segment axes with gravity included, ``R^T (a - g)`` (what an
  accelerometer reads: at rest on a seat, z down, it reads -g along the
  vertical), sampled at every occupant step;
* belt load cells: the tension of the CBELT elements named by
  ``PARAM,LOADCELL,<SET1 of CBELT ids>`` (bajadyn), every FE cycle;
* per CONTACT: the force on the FE nodes, and the interface energy of the
  FE contacts, every FE cycle;
* node accelerometers: the GRIDs named by ``PARAM,ACCGRID,<SET1 of GRID
  ids>`` (bajadyn; a frame accelerometer), their central-difference
  acceleration (v^{n+1/2} - v^{n-1/2}) / ((dt_old + dt) / 2) at t^n, every FE
  cycle, kinematic (no gravity), the same quantity as ``/node/acceleration``
  of the output frames but without their aliasing: a frame node vibrates far
  above half the output frame rate, and sampled there its acceleration folds
  down (the thesis sled's frame z at 1 kHz frames: 5-113 g raw samples).

Decimation never aliases: each raw series is put on a uniform grid at its
median raw step (linear interpolation; the explicit step varies by well
under a percent between cycles), low-passed by a zero-phase 8-pole
Butterworth (4 poles forward and back) at 0.35 of the output rate, then
sampled at the output times (the ends padded by odd reflection about a line
fitted through each end, `_pad_odd_about_fit`).  Content that would fold into the pass band
(below 0.35 of the output rate, so from 0.65 of it up) is attenuated by at
least 43 dB (48 dB at 0.7, 73 dB at the output rate; 25 dB at half of it,
which folds onto itself above the pass band) (tests/test_coupled_settle.py
``test_instrument_decimation_does_not_alias``).  The output rate is the
run's ``instrument_dt`` (default 0.1 ms: 10 kHz, enough for CFC 1000).
HIC15 / HIC36 come from the head channel (resultant, CFC 1000) and the
3 ms clip from the chest channel (resultant, CFC 180), as a sled test's
data processing does; gravity is included in both, as in a test.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..errors import InputError
from ..explicit.kernels import JIT
from .exchange import local_acceleration
from .mount import integer_param

__all__ = ["Instruments", "decimate", "ACCELEROMETERS"]

G0 = 9.80665
# accelerometer -> segment names it may have in an .ain (first match wins)
ACCELEROMETERS = (("head", ("H", "HEAD", "HD")), ("chest", ("UT", "CHEST", "THORAX", "UTOR")),
                  ("pelvis", ("LT", "PELVIS", "PELV", "LTOR")))
DEFAULT_INSTRUMENT_DT = 1e-4     # s: 10 kHz
FIRST_ROWS = 4096                # raw samples a table holds before it first grows


@njit(**JIT)
def take_rows(v, idx, out):
    """out (k, 3) = v[idx] (no temporary: it runs every FE cycle)."""
    for k in range(idx.shape[0]):
        for d in range(3):
            out[k, d] = v[idx[k], d]


@njit(**JIT)
def fe_sample(table, row, t, belt_force, cell_idx, f_contact, e_contact, node_table, node_row,
              v, node_idx, v_old, h):
    """Row ``row`` of the FE table: t, the load cells' belt forces, the
    contacts' forces (n_contact, 3) flattened and their energy (only with
    contacts): the columns of `Instruments.t_fe`, `belt`, `contact`, `energy`;
    with ``node_row`` >= 0 that row of ``node_table`` (k, 3) = (v[node_idx] -
    v_old) / h, the node accelerometers' central difference (h the mean of
    the two steps [s]), and v_old = v[node_idx] for the next one.  One call
    per FE cycle."""
    if node_row >= 0:
        for k in range(node_idx.shape[0]):
            for d in range(3):
                node_table[node_row, k, d] = (v[node_idx[k], d] - v_old[k, d]) / h
                v_old[k, d] = v[node_idx[k], d]
    table[row, 0] = t
    k = 1
    for c in range(cell_idx.shape[0]):
        table[row, k] = belt_force[cell_idx[c]]
        k += 1
    for c in range(f_contact.shape[0]):
        for d in range(3):
            table[row, k] = f_contact[c, d]
            k += 1
    if f_contact.shape[0]:
        table[row, k] = e_contact


def _grown(table):
    """A copy of ``table`` twice as long (its new rows zero)."""
    grown = np.zeros((2 * table.shape[0],) + table.shape[1:])
    grown[:table.shape[0]] = table
    return grown


def decimate(t_raw, x_raw, t_out, cutoff_ratio=0.35):
    """Samples of ``x_raw`` (n, ...) at times ``t_raw`` (n,) at the uniform
    ``t_out``, low-passed first (zero-phase Butterworth, 4 poles each way, at
    ``cutoff_ratio`` / dt_out) so that no content above half the output rate
    folds back.  Raw steps coarser than the output step are interpolated
    (no filtering is needed then)."""
    from scipy.signal import butter, sosfiltfilt

    t_raw = np.asarray(t_raw, float)
    x_raw = np.asarray(x_raw, float)
    flat = x_raw.reshape(len(t_raw), -1)
    if len(t_raw) < 2 or len(t_out) == 0:
        return np.zeros((len(t_out),) + x_raw.shape[1:])
    dt_out = float(t_out[1] - t_out[0]) if len(t_out) > 1 else float(t_raw[-1] - t_raw[0])
    h = float(np.median(np.diff(t_raw)))
    fc = cutoff_ratio / dt_out
    if h > 0 and fc < 0.45 / h:
        t_u = np.arange(t_raw[0], t_raw[-1] + 0.5 * h, h)
        u = np.column_stack([np.interp(t_u, t_raw, flat[:, j]) for j in range(flat.shape[1])])
        sos = butter(4, fc * 2.0 * h, output="sos")
        pad = min(len(t_u) - 1, 3 * int(math.ceil(1.0 / (fc * h))))
        if pad > 0:
            u = sosfiltfilt(sos, _pad_odd_about_fit(u, pad), axis=0, padtype=None)[pad:-pad]
    else:
        t_u, u = t_raw, flat
    out = np.column_stack([np.interp(t_out, t_u, u[:, j]) for j in range(u.shape[1])])
    return out.reshape((len(t_out),) + x_raw.shape[1:])


def _pad_odd_about_fit(u, pad):
    """``u`` (n, m) extended by ``pad`` samples at each end by odd reflection
    about the value a least-squares line through that end's ``pad + 1``
    samples takes at the end sample.  Reflecting about the end sample itself
    (scipy's ``padtype="odd"``) makes the filtered end follow that one raw
    sample: a frame node ringing at hundreds of g ended the thesis sled's
    10 kHz channel on a 30-290 g spike.  A ramp continues exactly either way."""
    n = len(u)
    k = np.arange(pad + 1, dtype=float)

    def anchor(block):                       # block[0] is the end sample
        kc = k - k.mean()
        slope = (kc @ (block - block.mean(axis=0))) / (kc @ kc)
        return block.mean(axis=0) - slope * k.mean()

    head = anchor(u[:pad + 1])
    tail = anchor(u[n - 1 - pad:][::-1])
    return np.concatenate([2.0 * head - u[1:pad + 1][::-1], u,
                           2.0 * tail - u[n - 1 - pad:n - 1][::-1]])


def _set_param(model, name, ids_in_model, card, what):
    """(ids, indices into ``ids_in_model``) of PARAM,<name>,<SET1 of ``card``
    ids> (``what``: how a message names them); none when the PARAM is absent."""
    if name not in model.params:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    sid, where = integer_param(model, name, f"the id of a SET1 of {card} ids", minimum=0)
    if sid not in model.sets:
        raise InputError(f"{where}: PARAM,{name} names SET1 {sid}, which is not in the deck")
    ids = np.asarray(model.sets[sid], np.int64)
    pos = {int(e): k for k, e in enumerate(ids_in_model)}
    bad = [int(e) for e in ids if int(e) not in pos]
    if bad or not len(ids):
        raise InputError(f"{where}: PARAM,{name}: SET1 {sid} must list {what}; "
                         f"{'empty' if not len(ids) else f'not a {card}: ' + str(bad[:5])}")
    return ids, np.array([pos[int(e)] for e in ids], np.int64)


def _loadcells(model, sa):
    """(element ids, indices into the belts) of PARAM,LOADCELL,<SET1>."""
    return _set_param(model, "LOADCELL", sa.belt_id, "CBELT", "CBELT element ids")


def _accel_grids(model, sa):
    """(GRID ids, node indices) of PARAM,ACCGRID,<SET1 of GRID ids>."""
    return _set_param(model, "ACCGRID", sa.node_id, "GRID", "GRID ids")


class Instruments:
    """Raw instrument samples of a coupled run (see the module doc).

    ``om``: the occupant model (segment names), ``ka``: its kernel arrays
    (gravity, segment count), ``model``/``sa``: the FE model and arrays,
    ``n_contact``: number of CONTACTs."""

    def __init__(self, om, ka, model, sa, n_contact):
        names = [str(n).strip().upper() for n in om.seg_name]
        self.accel = []                      # (label, segment index, segment name)
        for label, aliases in ACCELEROMETERS:
            k = next((names.index(a) for a in aliases if a in names), None)
            if k is not None:
                self.accel.append((label, k, names[k]))
        self.acc_seg = np.array([k for _, k, _ in self.accel], np.int64)
        self.gravity = np.asarray(ka.gravity, float)
        self.cell_id, self.cell_idx = _loadcells(model, sa)
        self.node_id, self.node_idx = _accel_grids(model, sa)
        self.n_contact = int(n_contact)
        # FE table columns: t, load cells, contact forces (n_contact x 3), contact energy
        self._fe_width = 1 + len(self.cell_idx) + (3 * self.n_contact + 1 if self.n_contact else 0)
        self._no_contact = np.zeros((0, 3))
        self._v0 = np.zeros((0, 3))          # stands for v when record_fe has none
        self.clear()

    def clear(self):
        """Drop every sample (the tables restart small)."""
        k, m = len(self.acc_seg), len(self.node_idx)
        self._t_occ, self._acc, self._n_occ = np.zeros(FIRST_ROWS), np.zeros((FIRST_ROWS, k, 3)), 0
        self._fe, self._n_fe = np.zeros((FIRST_ROWS, self._fe_width)), 0
        self._node_acc, self._n_node_acc = np.zeros((FIRST_ROWS, m, 3)), 0
        self._v_old = np.zeros((m, 3))
        self._have_v_old = False
        self._needs_velocity = m > 0
        self._dt_old = 0.0

    # the raw samples so far (views of the tables; empty when the run has no such channel)
    @property
    def t_occ(self):
        return self._t_occ[:self._n_occ]

    @property
    def acc(self):
        """(n, k, 3) m/s^2: the accelerometers' readings at `t_occ`."""
        return self._acc[:self._n_occ]

    @property
    def t_fe(self):
        return self._fe[:self._n_fe, 0]

    @property
    def belt(self):
        """(n, n_cell) N: the load cells' tensions at `t_fe`."""
        nc = len(self.cell_idx)
        return self._fe[:self._n_fe, 1:1 + nc] if nc else self._fe[:0, 0]

    @property
    def contact(self):
        """(n, n_contact, 3) N: each CONTACT's force on the FE nodes at `t_fe`."""
        a, nc = 1 + len(self.cell_idx), self.n_contact
        return self._fe[:self._n_fe, a:a + 3 * nc].reshape(-1, nc, 3) if nc else self._fe[:0, 0]

    @property
    def energy(self):
        """(n,) J: the FE contacts' interface energy at `t_fe`."""
        return self._fe[:self._n_fe, -1] if self.n_contact else self._fe[:0, 0]

    @property
    def node_acc(self):
        """(n, m, 3) m/s^2: the node accelerometers' central differences."""
        return self._node_acc[:self._n_node_acc]

    @property
    def needs_velocity(self):
        """True when the node accelerometers have no v^{n-1/2} for the next
        `record_fe`: `keep_velocity` (re)starts them (each `record_fe` keeps
        its v^{n+1/2} as the next cycle's, valid while nothing changes the
        velocities between cycles; `clear` drops it)."""
        return self._needs_velocity

    def keep_velocity(self, v, dt_old):
        """v^{n-1/2} of the node accelerometers and the step before, ahead of
        the FE cycle that `record_fe` records (``dt_old`` 0 on the first)."""
        if len(self.node_idx):
            take_rows(v, self.node_idx, self._v_old)
            self._have_v_old = True
            self._dt_old = float(dt_old)

    def record_occupant(self, t, body_rot, body_acc):
        """Accelerometer readings at time t (the occupant's force evaluation)."""
        if not len(self.acc_seg):
            return
        n = self._n_occ
        if n == len(self._t_occ):
            self._t_occ, self._acc = _grown(self._t_occ), _grown(self._acc)
        self._t_occ[n] = t
        local_acceleration(body_rot, body_acc, self.acc_seg, self.gravity, self._acc, n)
        self._n_occ = n + 1

    def record_fe(self, t, belt_force, f_contact, e_contact, v=None, dt=None):
        """The FE cycle t^n -> t^n + dt: belt and contact values at t^n; with
        ``v`` (v^{n+1/2}) the node accelerometers' a^n (`keep_velocity` gave
        v^{n-1/2})."""
        n, k = self._n_fe, -1
        if n == len(self._fe):
            self._fe = _grown(self._fe)
        h = 1.0
        if len(self.node_idx) and v is not None and self._have_v_old:
            k = self._n_node_acc
            if k == len(self._node_acc):
                self._node_acc = _grown(self._node_acc)
            self._n_node_acc = k + 1
            h = 0.5 * (self._dt_old + dt)
            self._dt_old = float(dt)          # with v, the next cycle's v^{n-1/2} (fe_sample)
            self._needs_velocity = False
        fe_sample(self._fe, n, float(t), belt_force, self.cell_idx,
                  f_contact if self.n_contact else self._no_contact, float(e_contact),
                  self._node_acc, k, self._v0 if v is None else v, self.node_idx, self._v_old, h)
        self._n_fe = n + 1

    def channels(self, dt_out, t_end=None):
        """{name: (t, values)} filtered and decimated to ``dt_out`` on one
        time axis (0, dt_out, ... up to the last raw sample of every series)."""
        series = [(self.t_occ, self.acc, "acceleration"), (self.t_fe, self.belt, "belt_force"),
                  (self.t_fe, self.contact, "contact_force"),
                  (self.t_fe, self.energy, "contact_energy"),
                  (self.t_fe, self.node_acc, "node_acceleration")]
        series = [(np.asarray(t[:len(v)]), np.asarray(v), nm) for t, v, nm in series
                  if len(v) >= 2]
        if not series:
            return {}
        t0 = max(t[0] for t, _, _ in series)
        end = min(t[-1] for t, _, _ in series)
        if t_end is not None:
            end = min(end, t_end)
        t_out = np.arange(t0, end + 1e-9 * dt_out, dt_out)
        return {nm: (t_out, decimate(t, v, t_out)) for t, v, nm in series}

    def raw_acceleration(self):
        return np.asarray(self.t_occ), np.asarray(self.acc)

    def injury(self, ch):
        """HIC15, HIC36 (head, CFC 1000) and the chest 3 ms clip (CFC 180) in g
        from the decimated channels ``ch`` (`channels`)."""
        from ..hic import clip_3ms, hic
        from ..cfc import cfc_filter

        res = {}
        if "acceleration" not in ch:
            return res
        t, a = ch["acceleration"]
        if len(t) < 8:
            return res
        dt = float(t[1] - t[0])
        labels = [lab for lab, _, _ in self.accel]
        if "head" in labels:
            k = labels.index("head")
            ag = np.linalg.norm(cfc_filter(a[:, k], dt, 1000), axis=1) / G0
            for name, win in (("hic15", 0.015), ("hic36", 0.036)):
                h = hic(t, ag, window=win)
                res[name] = float(h.value)
                res[name + "_window_s"] = [float(h.t1), float(h.t2)]
        if "chest" in labels and t[-1] - t[0] >= 0.003:  # no 3 ms value of a shorter record
            k = labels.index("chest")
            ag = np.linalg.norm(cfc_filter(a[:, k], dt, 180), axis=1) / G0
            res["chest_clip3ms_g"] = float(clip_3ms(t, ag))
        return res
