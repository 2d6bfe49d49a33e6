"""Benchmark of the explicit and coupled cycle: where a cycle's time goes.

    python scripts/bench_explicit.py [--cycles 2000] [--sizes 1000 10000] [--cases thesis-sled car]
                                     [--dt2ms DT [--dt2ms-limit F]] [--subcycle N] [--cpu]
                                     [--at T]

Prints, for the thesis-sled coupled case (decks/baja-car/thesis-sled/
sled.dat + loose.ain) and the car alone (decks/baja-car/car.dat), the
microseconds per cycle split into structure (`explicit.solver.step`: its
Python glue and compiled calls), occupant (`dynamics.step_euler` and the segment
kinematics), coupling (the rest of `CoupledRun.cycle`: the mount fit and
distribution, FE contacts, the exchange and its accounting, instruments)
and overhead (the time loop around the cycle: step control, output and
energy checks, progress), measured in one run; the ns per element-cycle of
the beam, shell and belt kernels on that model's own arrays against the
goals (issue 16: beam <= 60 ns, shell <= 100 ns, belt <= 50 ns); and the
projected wall time of a 1 s event at the run's step and at the DT2MS
targets 5, 8, 10 us (mass scaling changes the step, not the cost per
cycle; ``--dt2ms`` runs the cases mass-scaled, to measure that).
``--sizes`` adds the kernels on synthetic meshes of that many elements.
``--at T`` runs the coupled case untimed to the simulated time T [s] first
and times the cycles after it (late in an event the occupant's contacts and
belts are active, which the first cycles do not show).
One thread; a script, not a timed test (the machines are noisy:
read the split and the ratios, which one run measures together; on a
machine busy with other work ``--cpu`` times everything by the process's
CPU clock, which leaves out the time other processes held the core).
"""
import argparse
import math
import os
import sys
import time
import warnings

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np
from scipy.spatial.transform import Rotation

from bajadyn.explicit import kernels as K


def _best(fn, reps, inner):
    fn()                                   # compile / warm
    best = math.inf
    for _ in range(reps):
        t0 = CLOCK()
        for _ in range(inner):
            fn()
        best = min(best, (CLOCK() - t0) / inner)
    return best


def bench_beams(n, reps=5):
    x0 = np.c_[np.linspace(0, 0.05 * n, n + 1), np.zeros(n + 1), np.zeros(n + 1)]
    conn = np.c_[np.arange(n), np.arange(1, n + 1)].astype(np.int64)
    rng = np.random.default_rng(0)
    x = x0 + rng.normal(scale=1e-4, size=x0.shape)
    rot = Rotation.from_rotvec(rng.normal(scale=1e-3, size=(n + 1, 3))).as_matrix()
    off = np.zeros((n, 2, 3))
    e0 = np.tile(np.eye(3), (n, 1, 1))
    l0 = np.full(n, 0.05)
    p = np.ones(n)
    f = np.zeros((n + 1, 3))
    m = np.zeros((n + 1, 3))
    res = np.zeros((n, 8))
    inner = max(1, 200000 // n)
    kb = np.c_[4 * p, 2 * p, 4 * p] * 2.8e3 / 0.05        # E I / L (4, 2, 4)
    t = _best(lambda: K.beam_forces(x, rot, conn, off, e0, l0, 4e7 * p / 0.05, 3e3 * p / 0.05, kb,
                                    kb.copy(), f, m, res), reps, inner)
    return t / n * 1e9


def _grid(n):
    nx = int(math.sqrt(n))
    ny = max(1, n // nx)
    xs, ys = np.meshgrid(np.linspace(0, 0.02 * nx, nx + 1), np.linspace(0, 0.02 * ny, ny + 1))
    x0 = np.c_[xs.ravel(), ys.ravel(), np.zeros(xs.size)]
    nid = lambda i, j: j * (nx + 1) + i
    conn = np.array([[nid(i, j), nid(i + 1, j), nid(i + 1, j + 1), nid(i, j + 1)]
                     for j in range(ny) for i in range(nx)], np.int64)
    return x0, conn


def bench_shells(n, reps=5):
    x0, conn = _grid(n)
    ne = len(conn)
    rng = np.random.default_rng(1)
    x = x0 + rng.normal(scale=1e-5, size=x0.shape)
    v = rng.normal(scale=1e-2, size=x0.shape)
    w = rng.normal(scale=1e-1, size=x0.shape)
    s = np.zeros((ne, 8))
    f = np.zeros_like(x)
    m = np.zeros_like(x)
    fh, mh = np.zeros_like(x), np.zeros_like(x)
    one = np.ones(ne)
    inner = max(1, 100000 // ne)
    t = _best(lambda: K.shell_forces(x, v, w, conn, 0.002 * one, 2e11 * one, 0.3 * one, 7850 * one,
                                     one, 0.1 * one, 1e-7, s, f, m, fh, mh), reps, inner)
    return t / ne * 1e9


def bench_belts(n, reps=5):
    x0 = np.c_[np.linspace(0, 0.01 * n, n + 1), np.zeros(n + 1), np.zeros(n + 1)]
    x = x0 * 1.03
    conn = np.c_[np.arange(n), np.arange(1, n + 1)].astype(np.int64)
    rng = np.random.default_rng(2)
    v = rng.normal(size=x.shape)
    ptr = np.array([0, 12, 24])
    tx = np.r_[np.linspace(0, 0.2, 12), np.linspace(0, 0.2, 12)]
    ty = np.r_[np.linspace(0, 1, 12) ** 1.5 * 1e4, np.linspace(0, 1, 12) ** 2 * 2e4]
    ex = np.zeros(2, np.int64)
    lu = np.full(n, 0.01)
    lmin = np.zeros(n)
    load = np.zeros(n, np.int64)
    unload = np.ones(n, np.int64)
    damp = np.full(n, 0.1)
    eps_max = np.where(np.arange(n) % 2 == 0, 0.05, 0.0)
    shift = np.full(n, np.nan)
    f = np.zeros_like(x)
    res = np.zeros(n)
    inner = max(1, 200000 // n)
    t = _best(lambda: K.belt_forces(x, v, conn, lu, lmin, load, unload, damp, ptr, tx, ty, ex,
                                    eps_max, shift, f, res, np.zeros(n)), reps, inner)
    return t / n * 1e9


def bench_nodes(n, reps=5):
    rng = np.random.default_rng(3)
    mass = rng.uniform(0.1, 1, n)
    j = rng.uniform(1e-5, 1e-4, n)
    one = np.ones(n, np.uint8)
    fix = np.zeros(n, np.int64)
    frame = np.tile(np.eye(3), (n, 1, 1))
    v, w, fe, me, fi, mi = (rng.normal(size=(n, 3)) * 1e-6 for _ in range(6))
    x = rng.normal(size=(n, 3))
    rot = np.tile(np.eye(3), (n, 1, 1))
    g = np.zeros(3)
    en = np.zeros(8)
    inner = max(1, 200000 // n)

    def cyc():
        K.velocity_update(1e-6, 1e-6, mass, j, one, one, fix, frame, v, w, fe, me, fi, mi, g, 0.0, en)
        K.position_update(1e-6, one, one, x, v, w, rot)
    return _best(cyc, reps, inner) / n * 1e9


THESIS_DECK = """CEND
ENDTIME = 1.0
SPC = 1
BEGIN BULK
PARAM,UNITS,SI
"""


ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]
CLOCK = time.perf_counter          # --cpu: time.process_time (leaves out other processes' time)
GOALS_NS = dict(beam=60.0, shell=100.0, belt=50.0)
DT2MS_TARGETS = (5e-6, 8e-6, 10e-6)


class _Timer:
    """Wall time accumulated per label by wrapping attributes (works on the
    old and the new code: missing names are skipped)."""

    def __init__(self):
        self.t = {}

    def wrap(self, obj, name, label):
        f = getattr(obj, name, None)
        if f is None:
            return
        acc = self.t

        def timed(*a, **k):
            t0 = CLOCK()
            try:
                return f(*a, **k)
            finally:
                acc[label] = acc.get(label, 0.0) + CLOCK() - t0
        setattr(obj, name, timed)


def kernel_ns(sa, st, reps=20):
    """ns per element-cycle of the beam, shell and belt kernels on the
    model's arrays at the state ``st`` (scratch force arrays)."""
    f, m = np.zeros_like(st.f_int), np.zeros_like(st.m_int)
    hf, hm = np.zeros_like(st.f_int), np.zeros_like(st.m_int)
    out = {}
    if len(sa.beam_id):
        res = st.beam_res.copy()
        out["beam"] = (len(sa.beam_id), lambda: K.beam_forces(
            st.x, st.rot, sa.beam_conn, sa.beam_off, sa.beam_e0, sa.beam_l0, sa.beam_ka,
            sa.beam_kt, sa.beam_kz, sa.beam_ky, f, m, res))
    if len(sa.shell_id):
        res_s = st.shell_res.copy()
        out["shell"] = (len(sa.shell_id), lambda: K.shell_forces(
            st.x, st.v, st.w, sa.shell_conn, sa.shell_t, sa.shell_e, sa.shell_nu, sa.shell_rho,
            sa.shell_bend, sa.shell_hg, 0.0, res_s, f, m, hf, hm))
    if len(sa.belt_id):
        em, sh, r1, r2 = st.belt_eps_max.copy(), st.belt_shift.copy(), st.belt_res.copy(), \
            st.belt_damp_res.copy()
        out["belt"] = (len(sa.belt_id), lambda: K.belt_forces(
            st.x, st.v, sa.belt_conn, sa.belt_lu, sa.belt_lmin, sa.belt_load, sa.belt_unload,
            sa.belt_damp, sa.tab_ptr, sa.tab_x, sa.tab_y, sa.tab_extrap, em, sh, f, r1, r2))
    return {k: (n, _best(fn, reps, 10) / n * 1e9) for k, (n, fn) in out.items()}


def _print_split(name, n_cycles, wall, parts, dt, sa, st):
    per = wall / n_cycles
    print(f"{name}: {n_cycles} cycles at dt {dt * 1e6:.3f} us, {per * 1e6:.0f} us per cycle "
          f"({sa.n_node} nodes, {len(sa.beam_id)} beams, {len(sa.shell_id)} shells, "
          f"{len(sa.belt_id)} belts)")
    for label, t in parts.items():
        print(f"  {label:<10} {t / n_cycles * 1e6:8.0f} us  {100 * t / wall:5.1f} %")
    for kind, (n, ns) in kernel_ns(sa, st).items():
        print(f"  {kind:<6} kernel {ns:7.1f} ns per element-cycle (goal <= {GOALS_NS[kind]:g} ns, "
              f"{'met' if ns <= GOALS_NS[kind] else f'{ns / GOALS_NS[kind]:.1f} x the goal'}), "
              f"{n * ns / 1e3:.0f} us per cycle")
    proj = ", ".join(f"{per / t:.0f} s at {t * 1e6:g} us" for t in DT2MS_TARGETS)
    print(f"  1 s event: {per / dt:.0f} s wall at the run's step; {proj} (goal <= 60 s)")


def _mass_scaling(model, dt2ms, limit):
    """{"mass_scaling": the DT2MS spec} for `prepare` / `CoupledRun`, or {}
    (no keyword: the code before DT2MS runs too)."""
    if not dt2ms:
        return {}
    from bajadyn.explicit.prepare import mass_scaling_from_model
    return {"mass_scaling": mass_scaling_from_model(model, dt2ms, limit)}


def bench_coupled(cycles, dt2ms=None, limit=None, subcycle=1, at=0.0):
    """The thesis-sled coupled case: the split of `CoupledRun.cycle`
    (``subcycle``: FE cycles per occupant step, as OCCSUB) over ``cycles``
    cycles after the simulated time ``at`` [s]."""
    import bajadyn.coupled.run as R
    from bajadyn.ain import read_ain
    from bajadyn.coupled.instruments import Instruments
    from bajadyn.explicit.command import (controls_from_model, hourglass_from_model,
                                          rotary_scale_from_model)
    from bajadyn.model.build import build_model
    from bajadyn.occupant.model import build_occupant_model

    d = ROOT / "decks/baja-car/thesis-sled"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = build_model(d / "sled.dat")
        om = build_occupant_model(read_ain(d / "loose.ain"))
    ctl = controls_from_model(model, 1.0)
    rs, rcap = rotary_scale_from_model(model)
    cr = R.CoupledRun(model, om, ctl, hourglass=hourglass_from_model(model), rotary_scale=rs,
                      rotary_max=rcap, **_mass_scaling(model, dt2ms, limit),
                      **({"subcycle": subcycle} if subcycle > 1 else {}))
    cr.instruments = Instruments(om, cr.ka, model, cr.sa, len(model.contact_id))
    tm = _Timer()
    ctl.max_cycles = 30                      # warm (compiled already: the cache)
    cr.run()
    if at > 0:                               # untimed, to the window's start
        while cr.fst.t < at:
            before = cr.fst.cycle
            ctl.max_cycles = before + max(1, min(20000, int((at - cr.fst.t)
                                                            / max(cr.fst.dt_prev, 1e-9))))
            cr.run()
            if cr.fst.cycle == before:       # the run ended (its end time or a stop)
                raise SystemExit(f"the run stopped at t = {cr.fst.t:g} s, before --at {at:g}")
    n0 = cr.fst.cycle
    tm.wrap(R, "step", "structure")
    for name in ("step_euler", "kinematics"):
        tm.wrap(R.dynamics, name, "occupant")
    tm.wrap(cr, "cycle", "cycle")
    ctl.max_cycles = n0 + cycles
    t0 = CLOCK()
    cr.run()
    wall = CLOCK() - t0
    t = tm.t
    parts = dict(structure=t.get("structure", 0.0), occupant=t.get("occupant", 0.0))
    parts["coupling"] = t["cycle"] - parts["structure"] - parts["occupant"]
    parts["overhead"] = wall - t["cycle"]
    name = "thesis-sled coupled" + (f" (occupant every {subcycle} cycles)" if subcycle > 1 else "") \
        + (f", from t = {at:g} s" if at > 0 else "")
    _print_split(name, cycles, wall, parts, cr.fst.dt_prev, cr.sa, cr.fst)


def bench_car(cycles, dt2ms=None, limit=None):
    """The car alone (`explicit.solver.run`): structure cycle vs loop."""
    import bajadyn.explicit.solver as S
    from bajadyn.explicit import init_state, prepare
    from bajadyn.explicit.command import (controls_from_model, hourglass_from_model,
                                          rotary_scale_from_model)
    from bajadyn.model.build import build_model

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = build_model(ROOT / "decks/baja-car/car.dat")
    ctl = controls_from_model(model, 1.0)
    rs, rcap = rotary_scale_from_model(model)
    kw = _mass_scaling(model, dt2ms, limit)
    if kw:
        kw["step_factor"] = ctl.step_factor
    sa = prepare(model, hourglass=hourglass_from_model(model), rotary_scale=rs, rotary_max=rcap,
                 **kw)
    st = init_state(sa)
    ctl.max_cycles = 30
    S.run(sa, st, ctl)
    tm = _Timer()
    tm.wrap(S, "step", "structure")
    ctl.max_cycles = 30 + cycles
    t0 = CLOCK()
    S.run(sa, st, ctl)
    wall = CLOCK() - t0
    parts = dict(structure=tm.t["structure"], overhead=wall - tm.t["structure"])
    _print_split("car (structure alone)", cycles, wall, parts, st.dt_prev, sa, st)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=[])
    ap.add_argument("--cycles", type=int, default=2000)
    ap.add_argument("--cases", nargs="*", default=["thesis-sled", "car"],
                    choices=["thesis-sled", "car"])
    ap.add_argument("--dt2ms", type=float, default=None, metavar="DT",
                    help="run the cases with DT2MS mass scaling to the step DT [s]")
    ap.add_argument("--dt2ms-limit", type=float, default=None, metavar="F",
                    help="the added-mass limit (fraction of the model mass; default 0.005)")
    ap.add_argument("--subcycle", type=int, default=1, metavar="N",
                    help="thesis-sled: the occupant stepped every N FE cycles (OCCSUB N)")
    ap.add_argument("--cpu", action="store_true",
                    help="time by the process's CPU clock instead of the wall clock")
    ap.add_argument("--at", type=float, default=0.0, metavar="T",
                    help="thesis-sled: time the cycles after the simulated time T [s]")
    a = ap.parse_args(argv)
    if a.cpu:
        global CLOCK
        CLOCK = time.process_time
    print(f"numba threads: {os.environ.get('NUMBA_NUM_THREADS')}  (one core); clock: "
          f"{'process CPU' if a.cpu else 'wall'}")
    if a.sizes:
        print(f"{'elements':>9} {'beam ns':>9} {'shell ns':>9} {'belt ns':>9} {'node ns':>9}")
    for n in a.sizes:
        print(f"{n:>9} {bench_beams(n):9.1f} {bench_shells(n):9.1f} {bench_belts(n):9.1f} "
              f"{bench_nodes(n):9.1f}", flush=True)
    if "thesis-sled" in a.cases:
        bench_coupled(a.cycles, a.dt2ms, a.dt2ms_limit, a.subcycle, a.at)
    if "car" in a.cases:
        bench_car(a.cycles, a.dt2ms, a.dt2ms_limit)
    return 0


if __name__ == "__main__":
    sys.exit(main())
