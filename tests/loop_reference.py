"""Reference numbers of the explicit and coupled time loops (issue 16 goal 1,
issue 13 "one time loop"): the compiled loop must reproduce them to 1e-9.

``python tests/loop_reference.py --write`` runs every case in `CASES` with
the code on the path and stores, per output frame, the structure's
energies, peak displacements / velocities / element resultants and (coupled
cases) the exchange: vehicle force and moment, momentum, interface work,
the occupant's segment positions and kinetic energy, the whole-system
energy balance, the FE contact forces.  The stored file
``tests/data/loop_reference.json`` was written this way by the code of main
at commit 6f61932 (before the loop was compiled; after main's stick-slip
FE-contact friction, which changed the seated cases: the others are those of
2209222 within the tolerance; the two seated cases were stored again in
session 8, by the code then on main, after seated.dat's vehicle mount lost
the roll hoop's two shoulder-belt anchor GRIDs, a change of the deck; the
sub-cycled seated case again in session 9, after sub-cycled runs low-pass the
vehicle's velocity for the occupant, a change of the sub-cycled scheme that
moved its kinetic and internal energies by 1.5e-3 and 1.9e-3); every case again in
session 10, by the code then on main, after the rigid bodies' SPC constraints are
projected exactly (`kernels._project_rigid`) instead of by 40 Gauss-Seidel sweeps that
did not converge on the car's rear bodies (the car cases moved by up to 5e-4 of an
energy's scale; the enforced case, without rigid bodies, kept its numbers), with the null case: the
same runs with the initial FE positions moved by 1e-15 m (seeded noise), whose
differences (``noise``) are what rounding alone does to each quantity;
``tests/test_loop_identity.py`` recomputes the numbers with the current code
and compares (`compare`).

Everything is read in double precision inside the run's output callback
(the HDF5 series are float32 and would hide a 1e-9 change).  The cases are
short windows of the repository's decks plus one enforced-motion deck
written here (no repository deck has an SPCD).
"""
from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "tests" / "data" / "loop_reference.json"

# an SPCD/TLOAD1 ACCE base under a CELAS2 spring-mass and a CBAR-free rod
# chain: exercises `_enforce` (reaction, energy corrections) in the loop
ENFORCED_DECK = """CEND
ENDTIME = 0.004
SPC = 1
TLOAD = 1
BEGIN BULK
PARAM,UNITS,SI
PARAM,MAXSTEP,2.0E-6
GRID,1,,0.0,0.0,0.0,,23456
GRID,2,,1.0,0.0,0.0,,23456
GRID,3,,2.0,0.0,0.0,,3456
CONM2,10,1,,1.0
CONM2,11,2,,2.0
CONM2,12,3,,0.5
CELAS2,20,8.0E4,1,1,2,1
CELAS2,21,3.0E4,2,1,3,1
CELAS2,22,1.0E4,2,2,3,2
SPC1,1,1,1
SPCD,3,1,1,1.0
TLOAD1,1,3,,ACCE,7
TABLED1,7,,,,,,,,+
+,0.0,0.0,0.001,100.0,0.002,-50.0,0.01,0.0,+
+,ENDT
TIC,5,3,2,0.3
ENDDATA
"""

CASES = {
    "car": dict(deck="decks/baja-car/car.dat", end=3e-3, out=2.5e-4),
    "enforced": dict(deck=None, end=4e-3, out=2.5e-4),
    "coupled": dict(deck="decks/baja-car/coupled.dat", ain="decks/baja-car/driver.ain",
                    end=3e-3, out=2.5e-4),
    "seated": dict(deck="decks/baja-car/seated.dat", ain="decks/baja-car/driver_fe.ain",
                   end=3e-3, out=2.5e-4),
    "seated_sub3": dict(deck="decks/baja-car/seated.dat", ain="decks/baja-car/driver_fe.ain",
                        end=3e-3, out=2.5e-4, subcycle=3),
}


def _structure_row(sa, st, e):
    row = {f"energy/{k}": float(v) for k, v in e.items()}
    row["t"] = float(st.t)
    row["cycle"] = float(st.cycle)
    row["peak/displacement"] = float(np.abs(st.x - sa.node_x0).max())
    row["peak/velocity"] = float(np.abs(st.v).max())
    row["peak/angular_velocity"] = float(np.abs(st.w).max())
    row["sum/displacement"] = (st.x - sa.node_x0).sum(axis=0).tolist()
    row["sum/velocity"] = st.v.sum(axis=0).tolist()
    for name in ("beam_res", "shell_res", "belt_res", "enf_reaction"):
        a = getattr(st, name)
        row[f"peak/{name}"] = float(np.abs(a).max()) if a.size else 0.0
    return row


def _deck_path(case, tmp):
    if case["deck"] is not None:
        return ROOT / case["deck"]
    p = Path(tmp) / "enforced.dat"
    p.write_text(ENFORCED_DECK)
    return p


def _perturb(x, amplitude):
    """Add seeded uniform noise of ``amplitude`` [m] to the positions x (the
    tolerance's null case: what one rounding of the inputs does)."""
    if amplitude:
        x += np.random.default_rng(7).uniform(-amplitude, amplitude, x.shape)


def run_case(name, tmp, perturb=0.0):
    """{key: list over output frames} of case ``name`` (scratch dir ``tmp``);
    ``perturb`` [m]: noise added to the initial FE positions."""
    from bajadyn.explicit.command import (controls_from_model, hourglass_from_model,
                                          rotary_scale_from_model)
    from bajadyn.model.build import build_model

    case = CASES[name]
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = build_model(_deck_path(case, tmp))
        ctl = controls_from_model(model, case["end"])
        ctl.output_dt = case["out"]
        rs, rcap = rotary_scale_from_model(model)
        if case.get("ain") is None:
            from bajadyn.explicit import init_state, prepare
            from bajadyn.explicit.solver import run
            sa = prepare(model, hourglass=hourglass_from_model(model), rotary_scale=rs,
                         rotary_max=rcap)
            st = init_state(sa)
            _perturb(st.x, perturb)
            summary = run(sa, st, ctl, output=lambda sa_, st_, e: rows.append(
                _structure_row(sa_, st_, e)))
        else:
            from bajadyn.ain import read_ain
            from bajadyn.coupled.run import CoupledRun
            from bajadyn.occupant.model import build_occupant_model
            om = build_occupant_model(read_ain(ROOT / case["ain"]))
            cr = CoupledRun(model, om, ctl, hourglass=hourglass_from_model(model),
                            rotary_scale=rs, rotary_max=rcap, subcycle=case.get("subcycle", 1))
            n = om.n_seg
            _perturb(cr.fst.x, perturb)

            def output(c, e):
                row = _structure_row(c.sa, c.fst, e)
                row.update({"coupled/vehicle_force": c.force.tolist(),
                            "coupled/vehicle_moment": c.moment_c.tolist(),
                            "coupled/momentum": c.p_total.tolist(),
                            "coupled/interface_work": float(c.interface_work),
                            "occupant/kinetic": float(c.occupant_kinetic()),
                            "occupant/body_pos": c.ost.body_pos[:n].ravel().tolist(),
                            "occupant/qvel": c.ost.qvel.tolist()})
                for k, v in c.system_energy(e).items():
                    row[f"system/{k}"] = float(v)
                if c.fe is not None:
                    row["contact/force"] = c.fe.f_contact.ravel().tolist()
                    row["contact/energy"] = float(c.fe.interface_energy)
                    row["contact/pen_max"] = float(c.fe.pen.max()) if len(c.fe.pen) else 0.0
                rows.append(row)

            summary = cr.run(output=output)
    out = {k: [r[k] for r in rows] for k in rows[0]}
    out["summary/cycles"] = [float(summary["cycles"])]
    out["summary/dt_initial"] = [float(summary["dt_initial"])]
    return out


# ratios of compared energies (the stored references' t = 0 frame has +-1 from 1e-23 J of
# rounding, written as 0 since session 8): not compared themselves
DERIVED = ("energy/error", "energy/ratio", "system/error")
NOISE_PERTURBATION = 1e-15       # m, the null case: a few ulps of the coordinates (~1 m)


def differences(ref, new):
    """{key: largest frame difference / the key's largest magnitude}."""
    out = {}
    for k, a in ref.items():
        if k in DERIVED or k not in new:
            continue
        a, b = np.asarray(a, float), np.asarray(new[k], float)
        if a.shape == b.shape and a.size:
            out[k] = float(np.abs(a - b).max()) / max(float(np.abs(a).max()), 1e-300)
    return out


def compare(ref, new, noise=None, rtol=1e-9, margin=10.0):
    """Messages for every key whose frames differ by more than its
    tolerance (an empty list: identical): ``rtol`` times the key's largest
    magnitude, or ``margin`` times the reference code's own difference
    under the null case (``noise``: {key: relative difference when the
    initial positions move by `NOISE_PERTURBATION`}) where that is larger:
    a stiff element's force at a small strain amplifies the rounding of the
    positions (a belt at 0.04 N is stretched ~1e-9 m), so no reordering of a
    sum can keep it to 1e-9."""
    bad = []
    noise = noise or {}
    for k, a in ref.items():
        if k in DERIVED:
            continue
        if k not in new:
            bad.append(f"{k}: missing")
            continue
        a, b = np.asarray(a, float), np.asarray(new[k], float)
        if a.shape != b.shape:
            bad.append(f"{k}: shape {a.shape} vs {b.shape}")
            continue
        scale = max(float(np.abs(a).max()) if a.size else 0.0, 1e-300)
        d = float(np.abs(a - b).max()) if a.size else 0.0
        tol = max(rtol, margin * noise.get(k, 0.0))
        if d > tol * scale:
            bad.append(f"{k}: max difference {d:.3e} = {d / scale:.2e} of {scale:.4g} "
                       f"(tolerance {tol:.1e})")
    return bad


if __name__ == "__main__":
    import tempfile
    if "--write" not in sys.argv:
        sys.exit("usage: python tests/loop_reference.py --write")
    with tempfile.TemporaryDirectory() as tmp:
        data = {name: run_case(name, tmp) for name in CASES}
        noise = {name: differences(data[name], run_case(name, tmp, NOISE_PERTURBATION))
                 for name in CASES}
    REFERENCE.write_text(json.dumps(dict(made_by=__doc__.split("\n\n")[1], cases=data,
                                         noise=noise)))
    print(f"wrote {REFERENCE}")
