"""``support-stiffness``: the "rigid" support was compliant.

Every degree of freedom constrained by an SPC/SPC1 entry of the boundary
becomes a grounded spring: translations get ``kt`` [N/m], rotations ``kr``
[N m/rad].  GRID PS constraints are not the boundary and stay.  As cards:
one ``CELAS2`` to ground per dof, replacing the SPC/SPC1 entries.  The
null (unchanged) model is ``kt = kr = inf``; the search bounds reach far
enough (1e11 N/m, 1e9 N m/rad) to be rigid for a frame of tubes, and ``kr``
down to 1 N m/rad, a pinned support (a fit ending there is an answer: the
support carries no moment, as CalculiX's translational springs alone).
"""
import math
from dataclasses import replace

import numpy as np

from ...deck.writer import make_card
from ...model.fields import record_grids
from .base import Effect, Parameter, next_element_id, unit_system_of


def boundary_dofs(model):
    """Constrained dofs that come from SPC/SPC1 entries (sorted int64), not GRID PS."""
    data = model.data
    if data is None:
        return np.asarray(model.spc_dof, np.int64)
    dofs = set()
    for r in data.records.get("SPC1", []):
        for n in record_grids(model.node_id, r):
            for c in r["C"]:
                dofs.add(6 * int(n) + int(c) - 1)
    for r in data.records.get("SPC", []):
        for g, c, _ in r["entries"]:
            for ch in c:
                dofs.add(6 * int(model.node_index(int(g))) + int(ch) - 1)
    ps = set()
    grid = data.tables.get("GRID")
    if grid is not None and "PS" in grid.columns:
        for gid, code in zip(grid["ID"], grid["PS"]):
            if isinstance(code, str) and code.strip():
                for ch in code.strip():
                    ps.add(6 * int(model.node_index(int(gid))) + int(ch) - 1)
    chosen = set(int(d) for d in model.spc_dof)
    return np.array(sorted((dofs & chosen) - ps), np.int64)


def spc_cards(model):
    """The SPC/SPC1 cards whose constraints are all part of the active boundary."""
    bnd = set(boundary_dofs(model).tolist())
    out = []
    data = model.data
    for r in data.records.get("SPC1", []):
        ds = {6 * int(n) + int(c) - 1 for n in record_grids(model.node_id, r) for c in r["C"]}
        if ds and ds <= bnd:
            out.append(r.card)
    for r in data.records.get("SPC", []):
        ds = {6 * int(model.node_index(int(g))) + int(ch) - 1 for g, c, _ in r["entries"] for ch in c}
        if ds and ds <= bnd:
            out.append(r.card)
    return out


class SupportStiffness(Effect):
    """Grounded springs instead of the SPC'd boundary (module docstring)."""

    name = "support-stiffness"
    kinds = ("impact", "frequencies")
    summary = "a compliant support (the clamp or table is not rigid)"
    parameters = (
        Parameter("kt", "N/m", 1.0e4, 1.0e11, 1.0e7, log=True, null=math.inf),
        # down to 1 N m/rad: pinned for a frame of tubes (EI / L ~ 4e3 N m/rad for 0.5 m of
        # the main tube), so the lower bound is the pinned support, an answer
        Parameter("kr", "N m/rad", 1.0, 1.0e9, 1.0e5, log=True, null=math.inf, limit=0.0),
    )

    def applies_to(self, subject):
        return len(boundary_dofs(subject.model)) > 0

    def extra_starts(self, subject):
        # three single starts, and a 4 x 4 log-grid scan whose best point starts a fourth fit
        # (the chi2 surface has separate basins along kr when kr is poorly seen)
        scan = [{"kt": kt, "kr": kr} for kt in (3e5, 1e6, 3e6, 1e7) for kr in (1e4, 1e5, 1e6, 1e7)]
        return [{"kt": 1.0e5, "kr": 1.0e3}, {"kt": 1.0e9, "kr": 1.0e4}, scan]

    def modify(self, subject, values, location=None):
        model = subject.model
        bnd = boundary_dofs(model)
        keep = ~np.isin(model.spc_dof, bnd)
        k = np.where(bnd % 6 < 3, float(values["kt"]), float(values["kr"]))
        first = next_element_id(model)
        new = replace(
            model,
            spc_dof=model.spc_dof[keep], spc_value=model.spc_value[keep],
            spring_id=np.concatenate([model.spring_id, first + np.arange(len(bnd), dtype=np.int64)]),
            spring_dof=np.concatenate([model.spring_dof.reshape(-1, 2),
                                       np.column_stack([bnd, np.full(len(bnd), -1, np.int64)])]),
            spring_k=np.concatenate([model.spring_k, k]),
            spring_ge=np.concatenate([model.spring_ge, np.zeros(len(bnd))]))
        return subject.with_model(new)

    def location_json(self, subject, location):
        model = subject.model
        grids = np.unique(model.node_id[boundary_dofs(model) // 6])
        return {"grids": [int(g) for g in grids]}

    def cards(self, deck, subject, values, location=None):
        from .base import AppliedCards
        model = subject.model
        us = unit_system_of(model)
        bnd = boundary_dofs(model)
        eid = next_element_id(model)
        add = []
        for d in bnd:
            grid = int(model.node_id[d // 6])
            comp = int(d % 6) + 1
            k_si = float(values["kt"]) if comp <= 3 else float(values["kr"])
            k_deck = k_si / (us.stiffness if comp <= 3 else us.rot_stiffness)
            add.append(make_card("CELAS2", [eid, float(k_deck), grid, comp]))
            eid += 1
        dropped = spc_cards(model)
        grids = sorted({int(model.node_id[d // 6]) for d in bnd})
        comment = [
            f"support-stiffness: the SPC/SPC1 boundary ({len(bnd)} dofs at GRIDs "
            f"{', '.join(map(str, grids))}) replaced by grounded CELAS2 springs",
            f"  kt = {float(values['kt']):.6g} N/m, kr = {float(values['kr']):.6g} N m/rad (SI; "
            f"written in {us.name} units), CELAS2 {add[0].fields[1]}..{add[-1].fields[1]}" if add else "",
            f"  removed: {', '.join(f'{c.name} {c.fields[1]}' for c in dropped)}"
            " (case control SPC may now select an empty set)",
        ]
        return AppliedCards(add=add, drop=dropped, comment=[c for c in comment if c])
