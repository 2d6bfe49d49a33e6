"""Occupant-only (ATB-style) run of an ``.ain`` deck, written to HDF5.

:func:`run_occupant` reads the deck, builds the model, integrates with the
semi-implicit Euler step (default dt = 50 µs) and writes, through
:class:`bajadyn.results.ResultsWriter`, one frame every A.4 DT (or
``dt_output``):

=============================================  ===========================  =====
dataset                                        shape                        units
=============================================  ===========================  =====
occupant/segment_id (1-based), segment_name    [n_seg]                      1
occupant/position                              [nt, n_seg, 3] CG, inertial  m
occupant/orientation                           [nt, n_seg, 4]               1
occupant/velocity, velocity_local              [nt, n_seg, 3]               m/s
occupant/acceleration, acceleration_local      [nt, n_seg, 3]               m/s^2
occupant/angular_velocity(_local)              [nt, n_seg, 3]               rad/s
occupant/angular_acceleration(_local)          [nt, n_seg, 3]               rad/s^2
occupant/joint/angle                           [nt, n_joint, 3]             rad
occupant/joint/torque                          [nt, n_joint, 3] on child    N m
occupant/contact/plane/force, deflection       [nt, n_pc, 3], [nt, n_pc]    N, m
occupant/contact/segment/force, deflection     [nt, n_sc, 3], [nt, n_sc]    N, m
occupant/belt/tension, point_force             [nt, n_bp], [nt, n_bp, 3]    N
occupant/vehicle/position, velocity, accel.    [nt, n_veh, 3]               SI
channel/head_acceleration_time, _g             [n_sub] every step           s, g
=============================================  ===========================  =====

Orientation convention: unit quaternion (w, x, y, z), scalar first, of the
rotation taking segment axes to inertial axes (x_inertial = R(q) x_local);
inertial axes are ATB's (x forward, y right, z down).  "_local" series are
in the segment's own axes.  Accelerations are those of the CG (gravity not
included).  HIC15 and HIC36 of the head (segment named ``H``, resultant CG
acceleration in g, every integration step) are root attributes
``hic15``/``hic36`` with their windows.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..ain import read_ain
from ..hic import STANDARD_GRAVITY as G0
from ..hic import hic
from ..jit_cache import announce_compile
from . import dynamics
from .model import build_occupant_model
from .rotations import rot_to_quat
from .state import init_state, step
from .tree import kernel_arrays
from ..results import ResultsWriter, default_output

__all__ = ["run_occupant", "simulate", "occupant_frame_writer"]


def _frame(om, st):
    n = om.n_seg
    rot = st.body_rot[:n]
    loc = lambda v: np.einsum("sji,sj->si", rot, v[:n])  # noqa: E731  R^T v
    nv = om.n_vehicle
    return {
        "occupant/position": st.body_pos[:n],
        "occupant/orientation": np.array([rot_to_quat(r) for r in rot]),
        "occupant/velocity": st.body_vel[:n], "occupant/velocity_local": loc(st.body_vel),
        "occupant/acceleration": st.body_acc[:n],
        "occupant/acceleration_local": loc(st.body_acc),
        "occupant/angular_velocity": st.body_omega[:n],
        "occupant/angular_velocity_local": loc(st.body_omega),
        "occupant/angular_acceleration": st.body_alpha[:n],
        "occupant/angular_acceleration_local": loc(st.body_alpha),
        "occupant/joint/angle": st.joint_angle, "occupant/joint/torque": st.joint_torque,
        "occupant/contact/plane/force": st.pc_force,
        "occupant/contact/plane/deflection": st.pc_defl,
        "occupant/contact/segment/force": st.sc_force,
        "occupant/contact/segment/deflection": st.sc_defl,
        "occupant/belt/tension": st.sec_T, "occupant/belt/point_force": st.bp_force,
        "occupant/vehicle/position": st.body_pos[n:n + nv],
        "occupant/vehicle/velocity": st.body_vel[n:n + nv],
        "occupant/vehicle/acceleration": st.body_acc[n:n + nv],
    }


_UNITS = {"position": "m", "orientation": "1", "velocity": "m/s", "acceleration": "m/s^2",
          "angular_velocity": "rad/s", "angular_acceleration": "rad/s^2", "angle": "rad",
          "torque": "N m", "force": "N", "deflection": "m", "tension": "N",
          "point_force": "N"}


def _units(name):
    leaf = name.rsplit("/", 1)[-1].replace("_local", "")
    return _UNITS.get(leaf, "1")



_ENTITY = {"joint": "joint", "contact/plane": "plane_contact", "contact/segment": "segment_contact",
           "belt": "belt_point", "vehicle": "vehicle"}


def _series_dims(name, shape, n_seg):
    """Dimension of an occupant series' entity axis (the segment ids or a named index)."""
    if not shape:
        return None
    group = name[len("occupant/"):].rsplit("/", 1)[0] if name.count("/") > 1 else ""
    if group in _ENTITY:
        return (_ENTITY[group],)
    return ("occupant/segment_id",) if shape[0] == n_seg else None


def _components(name, shape):
    if len(shape) < 2:
        return None
    if name.endswith("/orientation"):
        return ("w", "x", "y", "z")
    if name.startswith("occupant/joint/"):
        return None                      # joint-axis components, not x y z
    return "xyz" if shape[-1] == 3 else None


def occupant_frame_writer(w, om, step_of=None):
    """Write ``om``'s static datasets (segment/joint ids and names) into the
    `ResultsWriter` ``w`` and return ``on_frame(t, state)``, which declares
    the occupant series at its first call and appends one frame of
    `_frame` per call.  ``step_of()`` gives the frame's solver cycle
    (default: the frame count)."""
    w.write_static("occupant/segment_id", np.arange(1, om.n_seg + 1), units="1", scale=True)
    w.write_static("occupant/segment_name", np.array(om.seg_name, dtype="S8"), units="1",
                   dims=("occupant/segment_id",))
    w.write_static("occupant/joint_name", np.array(om.joint_name, dtype="S8"), units="1",
                   dims=("joint",))
    shapes = {}

    def declare(st):
        for name, v in _frame(om, st).items():
            shapes[name] = v.shape
            w.series(name, v.shape, units=_units(name), dtype="f8",
                     dims=_series_dims(name, v.shape, om.n_seg),
                     components=_components(name, v.shape))

    def on_frame(t, st, extra=None):
        if not shapes:
            declare(st)
        vals = _frame(om, st)
        if extra:
            vals.update(extra)
        w.append_step(t, w.n_frames if step_of is None else step_of(), vals)

    on_frame.declare = declare
    return on_frame


def simulate(om, end_time=None, dt=5e-5, dt_output=None, pulse=True, progress=None,
             on_frame=None, method="euler", max_accel=1e5, anchor_base="none"):
    """Run ``om``; call ``on_frame(t, state)`` at every output time.

    Returns (head_t, head_g): the head CG resultant acceleration in g at
    every step (empty when no segment is named ``H``).  ``pulse=False``
    keeps the vehicle at its initial velocity (no C.3 pulse).
    ``anchor_base`` ("none", "ground", "vehicle") holds each base segment's
    CG fixed (see :func:`~bajadyn.occupant.tree.kernel_arrays`).  Raises
    :class:`~bajadyn.errors.NumericalError` naming segment, time and cause
    if the state stops being finite or a segment's CG acceleration exceeds
    ``max_accel`` (m/s^2).
    """
    ka = kernel_arrays(om, anchor_base=anchor_base)
    if not pulse:
        ka = ka._replace(veh_pulse_num=np.zeros_like(ka.veh_pulse_num))
    announce_compile(dynamics.advance, what="the occupant kernels")
    st = init_state(om, ka)
    dt_output = dt_output or om.dt_output or 1e-3
    end_time = end_time if end_time is not None else (om.dt_output * om.n_output_steps
                                                       or 0.1)
    n_out = int(round(end_time / dt_output))
    n_sub = max(1, int(round(dt_output / dt)))
    dt = dt_output / n_sub
    head = om.seg_name.index("H") if "H" in om.seg_name else -1
    head_t, head_g = [0.0], [float(np.linalg.norm(st.body_acc[head]) / G0)] if head >= 0 else []
    if on_frame:
        on_frame(0.0, st)
    for k in range(n_out):
        for _ in range(n_sub):
            step(ka, st, dt, method=method, seg_names=om.seg_name, max_accel=max_accel)
            if head >= 0:
                head_t.append(st.t)
                head_g.append(float(np.linalg.norm(st.body_acc[head]) / G0))
        if on_frame:
            on_frame(st.t, st)
        if progress:
            progress(k + 1, n_out)
    return np.array(head_t if head >= 0 else []), np.array(head_g)


def run_occupant(ain_path, out_path=None, end_time=None, progress=None, dt=5e-5,
                 dt_output=None, pulse=True, anchor_base="none", out_dir=None,
                 overwrite=False, command=None, on_writer=None):
    """Run the deck ``ain_path``; write HDF5 to ``out_path`` (default: the
    deck's stem + ``.h5`` in ``out_dir``, default the working directory);
    return the file's Path.  ``anchor_base`` as in :func:`simulate`;
    ``overwrite`` and ``on_writer(w)`` as in
    `bajadyn.explicit.command.run_structure`."""
    ain_path = Path(ain_path)
    out_path = Path(out_path) if out_path else default_output(ain_path, ".h5", out_dir)
    om = build_occupant_model(read_ain(ain_path))
    with ResultsWriter(out_path, inputs=[ain_path], command=command, overwrite=overwrite,
                       attrs={"solver": "bajadyn.occupant", "integrator":
                              "semi-implicit Euler, joint coordinates (ABA)",
                              "dt": dt, "pulse": bool(pulse), "anchor_base": anchor_base,
                              "orientation_convention": "quaternion (w, x, y, z), "
                              "segment axes -> inertial axes; inertial x forward, "
                              "y right, z down"}) as w:
        on_frame = occupant_frame_writer(w, om)

        head_t, head_g = simulate(om, end_time=end_time, dt=dt, dt_output=dt_output,
                                  pulse=pulse, progress=progress, on_frame=on_frame,
                                  anchor_base=anchor_base)
        if head_t.size:
            w.write_static("channel/head_acceleration_time", head_t, units="s", scale=True)
            w.write_static("channel/head_acceleration_g", head_g, units="g",
                           dims=("channel/head_acceleration_time",))
            # a run shorter than one sample interval has no HIC (t = 0 only)
            for name, win in (("hic15", 0.015), ("hic36", 0.036)) if head_t.size >= 2 else ():
                res = hic(head_t, head_g, window=win)
                w.set_attr(name, float(res.value))
                w.set_attr(name + "_window_s", [float(res.t1), float(res.t2)])
        w.set_attr("not_used", list(om.not_used))
    if on_writer is not None:
        on_writer(w)
    return w.final_path
