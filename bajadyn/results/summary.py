"""The summary ``bajadyn run`` prints: what a results file holds, in a few lines.

`run_summary(path)` reads a file written by `bajadyn.results.ResultsWriter`
and returns text: status, simulated time and frames, solver cycles and the
time step (initial, smallest), wall time, the energy balance (final
kinetic, internal, external work; the final and the largest absolute
energy-balance error), the largest value of each kind of history (node
displacement, velocity and acceleration magnitudes with their GRID; element
forces with their element; belt forces; occupant segment accelerations), and
HIC15/HIC36 where the file has a head (a segment named ``H``): from the
every-step head acceleration the occupant run stores, else from the output
frames (then coarser: the summary says at which interval).
`summary_dict` gives the same numbers as a dict.
"""
import json
import math

import numpy as np

from ..hic import STANDARD_GRAVITY, hic

# node series: (quantity, unit printed, factor from SI)
_NODE = (("displacement", "mm", 1e3), ("velocity", "m/s", 1.0),
         ("acceleration", "g", 1.0 / STANDARD_GRAVITY))


def _attr(r, name, default=None):
    v = r.file.attrs.get(name, default)
    if isinstance(v, bytes):
        v = v.decode()
    return v


def _json_attr(r, name):
    v = _attr(r, name)
    try:
        return json.loads(v) if isinstance(v, str) else v
    except ValueError:
        return v


def _ids(r, path):
    return np.asarray(r.get(path)) if path in r else None


def summary_dict(path):
    """The numbers of `run_summary` (dict; absent items left out)."""
    from .reader import open_results

    out = {}
    with open_results(path) as r:
        out["status"] = r.status
        t = r.time if "time" in r else np.zeros(0)
        out["frames"] = int(t.size)
        out["t_end_s"] = float(t[-1]) if t.size else 0.0
        for k in ("cycles", "dt_initial", "dt_min", "wall_time"):
            v = _json_attr(r, k)
            if isinstance(v, (int, float, np.integer, np.floating)):
                out[k] = float(v) if k != "cycles" else int(v)
        ms = _json_attr(r, "mass_scaling")
        if isinstance(ms, dict) and ms.get("added_mass_kg"):
            out["mass_scaling"] = ms
        if "energy/error" in r and t.size:
            err = np.asarray(r.get("energy/error"), float)
            # the solver's own rule: the balance is judged after cycle 10 (before,
            # the energies are too small for a ratio to mean anything)
            ok = np.isfinite(err) & (np.asarray(r.step)[:err.size] > 10)
            if ok.any():
                out["energy_error_final"] = float(err[ok][-1])
                out["energy_error_max"] = float(np.max(np.abs(err[ok])))
        for k in ("kinetic", "internal", "hourglass", "external_work", "occupant_kinetic"):
            name = f"energy/{k}"
            if name in r and t.size:
                out[f"energy_{k}_J"] = float(np.asarray(r.get(name))[-1])
        peaks = []
        node_ids = _ids(r, "mesh/node_id")
        for q, unit, factor in _NODE:
            name = f"node/{q}"
            if name in r and t.size and node_ids is not None:
                mag = np.linalg.norm(np.asarray(r.get(name), float), axis=2)
                if mag.size and np.isfinite(mag).any():
                    k, n = np.unravel_index(np.nanargmax(mag), mag.shape)
                    peaks.append((f"|node {q}|", mag[k, n] * factor, unit,
                                  f"GRID {int(node_ids[n])}", float(t[k])))
        for fam, ds in (("beam", "element/beam/force"), ("rod", "element/rod/force"),
                        ("belt", "element/belt/force"), ("spring", "element/spring/force")):
            ids = _ids(r, f"mesh/{fam}/element_id")
            if ids is None and ds in r and len(r.file[ds].dims[1]):
                ids = np.asarray(r.file[ds].dims[1][0][()]) + 1      # index: number from 1
            if ds in r and t.size and ids is not None:
                v = np.asarray(r.get(ds), float)
                v = v[..., 0] if v.ndim == 3 else v          # beams: axial force N
                if v.size and np.isfinite(v).any():
                    k, n = np.unravel_index(np.nanargmax(np.abs(v)), v.shape)
                    label = "beam axial force" if fam == "beam" else f"{fam} force"
                    peaks.append((label, v[k, n], r.units(ds).split(",")[0], f"element {int(ids[n])}",
                                  float(t[k])))
        if "constraint/enforced_reaction" in r and t.size:
            v = np.asarray(r.get("constraint/enforced_reaction"), float)
            if v.size and np.isfinite(v).any():
                k, n = np.unravel_index(np.nanargmax(np.abs(v)), v.shape)
                peaks.append(("enforced reaction", v[k, n], "N", f"dof {n + 1}", float(t[k])))
        names = None
        if "occupant/segment_name" in r:
            names = [s.decode().strip() if isinstance(s, bytes) else str(s).strip()
                     for s in r.get("occupant/segment_name")]
        if names and "occupant/acceleration" in r and t.size:
            a = np.linalg.norm(np.asarray(r.get("occupant/acceleration"), float), axis=2)
            if a.size and np.isfinite(a).any():
                k, n = np.unravel_index(np.nanargmax(a), a.shape)
                peaks.append(("|segment acceleration|", a[k, n] / STANDARD_GRAVITY, "g",
                              f"segment {names[n]}", float(t[k])))
        if "occupant/belt/tension" in r and t.size:
            v = np.asarray(r.get("occupant/belt/tension"), float)
            if v.size and np.isfinite(v).any():
                k, n = np.unravel_index(np.nanargmax(v), v.shape)
                peaks.append(("occupant belt tension", v[k, n], "N", f"point {n + 1}", float(t[k])))
        out["peaks"] = peaks
        hics = {}
        if "hic15" in r.file.attrs:
            for name in ("hic15", "hic36"):
                if name in r.file.attrs:
                    hics[name] = (float(r.file.attrs[name]), _json_attr(r, name + "_window_s"),
                                  _attr(r, "hic_basis", "every integration step"))
        elif names and "H" in names and "occupant/acceleration" in r and t.size >= 3:
            h = names.index("H")
            a_g = np.linalg.norm(np.asarray(r.get("occupant/acceleration"), float)[:, h], axis=1) \
                / STANDARD_GRAVITY
            ok = np.isfinite(a_g)
            dt = float(np.median(np.diff(t)))
            for name, win in (("hic15", 0.015), ("hic36", 0.036)) if ok.sum() >= 2 else ():
                res = hic(t[ok], a_g[ok], window=win)
                hics[name] = (float(res.value), [float(res.t1), float(res.t2)],
                              f"output frames every {dt * 1e3:.3g} ms")
        out["hic"] = hics
        settling = _json_attr(r, "settling")
        if isinstance(settling, dict) and "support_mean" in settling:
            out["settling"] = settling
        if "chest_clip3ms_g" in r.file.attrs:
            out["chest_clip3ms_g"] = float(r.file.attrs["chest_clip3ms_g"])
        if "energy/system_error" in r and t.size:
            e = np.asarray(r.get("energy/system_error"), float)
            out["system_energy_error_max"] = float(np.nanmax(np.abs(e))) if e.size else 0.0
    return out


def run_summary(path):
    """Text summary of a results file (see the module docstring)."""
    s = summary_dict(path)
    lines = [f"status {s['status']}: {s['frames']} frames to t = {s['t_end_s'] * 1e3:.4g} ms"]
    step = []
    if "cycles" in s:
        step.append(f"{int(s['cycles'])} cycles")
    if "dt_initial" in s:
        step.append(f"step {s['dt_initial']:.4g} s")
    if "dt_min" in s and math.isfinite(s["dt_min"]):
        step.append(f"smallest {s['dt_min']:.4g} s")
    if "wall_time" in s:
        step.append(f"wall time {s['wall_time']:.1f} s")
    if step:
        lines.append(", ".join(step))
    if "mass_scaling" in s:
        ms = s["mass_scaling"]
        parts = ", ".join(f"{k} {v:.4g} kg" for k, v in list(ms["added_mass_per_part_kg"].items())[:5])
        lines.append(f"mass scaling DT2MS {ms['target_step_s']:.4g} s: added {ms['added_mass_kg']:.4g} kg"
                     f" = {100 * ms['added_fraction']:.3g} % of {ms['physical_mass_kg']:.5g} kg on "
                     f"{ms['n_elements_scaled']} elements ({parts}); the energies use the scaled mass")
    energy = [f"{k[len('energy_'):-2].replace('_', ' ')} {s[k]:.4g} J" for k in
              ("energy_kinetic_J", "energy_internal_J", "energy_hourglass_J",
               "energy_external_work_J", "energy_occupant_kinetic_J") if k in s]
    if energy:
        lines.append("energy at the end: " + ", ".join(energy))
    if "energy_error_final" in s:
        lines.append(f"energy balance error {100 * s['energy_error_final']:+.3f} % at the end, "
                     f"largest |error| {100 * s['energy_error_max']:.3f} % "
                     "(total - initial kinetic - external work, over the largest energy)")
    if "system_energy_error_max" in s:
        lines.append(f"system energy balance (structure + occupant + contacts + mount): largest "
                     f"|error| {100 * s['system_energy_error_max']:.3f} %")
    if "settling" in s:
        st = s["settling"]
        lines.append(f"settled in {st['time']:.4g} s: seat reaction {st['support_mean']:.1f} N = "
                     f"{st['support_ratio_mean']:.4f} x the occupant's weight {st['weight']:.1f} N"
                     f" (mean over {1e3 * st['window_s']:.3g} ms undamped), deepest node "
                     f"{1e3 * st['max_penetration_settling']:.2f} mm, "
                     f"{'converged' if st['converged'] else 'NOT converged'}"
                     + (", joints locked while settling" if st.get("joints_locked") else ""))
    if s["peaks"]:
        lines.append("largest values:")
        for label, value, unit, where, when in s["peaks"]:
            lines.append(f"  {label:24} {value:12.5g} {unit:6} at {where}, t = {when * 1e3:.4g} ms")
    for name, (value, window, basis) in s["hic"].items():
        win = (f", window {window[0] * 1e3:.4g}-{window[1] * 1e3:.4g} ms"
               if isinstance(window, (list, tuple)) and len(window) == 2 else "")
        lines.append(f"{name.upper()} {value:.4g} (head, {basis}{win})")
    if "chest_clip3ms_g" in s:
        lines.append(f"chest 3 ms clip {s['chest_clip3ms_g']:.4g} g (CFC 180, gravity included)")
    return "\n".join(lines)
