"""The effect interface: a named, parameterised change of the model.

Contract
--------
An effect is a small object (a module-level class, so that it pickles to
worker processes) with

* ``name`` -- the name in docs/diagnose.md (``"support-stiffness"``);
* ``kinds`` -- the test kinds it explains: ``("impact", "frequencies")``
  for the structural effects, ``("transient",)`` for the occupant ones;
* ``parameters`` -- a tuple of `Parameter` (name, unit, bounds, start,
  log or linear search scale);
* ``locations(subject)`` -- ``None`` for a global effect, else the
  candidate locations (e.g. GRID ids) a search goes over;
* ``modify(subject, values, location)`` -- a *new* `Subject` with the
  effect applied (the input is never changed); ``values`` is a dict
  parameter name -> value in SI units;
* ``cards(deck, subject, values, location)`` -- how the effect writes
  itself into the deck: an `AppliedCards` (cards to add, cards to drop,
  ``$`` comment lines);
* ``describe(values, location)`` -- one line for reports.

Structural effects change ``subject.model`` (a `bajadyn.model.Model`).
Transient effects (belt slack, pretension, friction, stiffness scales,
joint damping, pulse shift) change the texts of the deck and the .ain
instead (``apply_texts``; `bajadyn.diagnose.effects.transient`), since
their runs go through the cached ``compare`` of those files.

``null_values()`` gives the parameter values that reproduce the unchanged
model (infinitely stiff support, zero mass, factor 1); the significance
test compares the fit against that nested baseline.
"""
import math
from dataclasses import dataclass, field, replace

import numpy as np


@dataclass(frozen=True)
class Parameter:
    """One fitted parameter of an effect.

    Attributes
    ----------
    name : str
        As in docs/diagnose.md (``"kt"``, ``"mass"``, ``"factor"``).
    unit : str
        SI unit text (``"N/m"``, ``"N m/rad"``, ``"kg"``, ``"1"``).
    lower, upper : float
        Bounds of the search (SI).
    start : float
        Starting guess (SI).
    log : bool
        Search on log10 of the value (positive quantities spanning decades).
    null : float
        The value at which the effect vanishes (may be a bound, or ``inf``
        for a stiffness).
    limit : float
        A physical end of the range other than the null, where a bound is an
        answer rather than the search range stopping the fit (``kr`` at its
        lower bound: a pinned support, which carries no moment); nan: none.
    """

    name: str
    unit: str
    lower: float
    upper: float
    start: float
    log: bool = True
    null: float = math.nan
    limit: float = math.nan

    def to_search(self, value):
        """Search coordinate of a value (log10 for log parameters)."""
        return math.log10(value) if self.log else float(value)

    def from_search(self, u):
        """Value of a search coordinate."""
        return 10.0 ** float(u) if self.log else float(u)

    def search_bounds(self):
        return self.to_search(self.lower), self.to_search(self.upper)


@dataclass(frozen=True, eq=False)
class Subject:
    """What an effect changes: the structural model, and the occupant model where an effect needs it.

    Attributes
    ----------
    model : bajadyn.model.Model
    occupant : object or None
        The occupant model of coupled runs (used by transient effects).
    """

    model: object
    occupant: object = None

    def with_model(self, model):
        return replace(self, model=model)


@dataclass(frozen=True)
class AppliedCards:
    """How an effect writes itself into a deck.

    Attributes
    ----------
    add : list of bajadyn.deck.Card
        Cards appended to the bulk data.
    drop : list of bajadyn.deck.Card
        Cards of the deck to remove (identity, e.g. the SPC1 the springs replace).
    replace : dict
        ``id(card) -> Card``: cards of the deck rewritten in place (scaled MAT1).
    comment : list of str
        Lines for the ``$`` block at the top of the written deck.
    """

    add: list = field(default_factory=list)
    drop: list = field(default_factory=list)
    replace: dict = field(default_factory=dict)
    comment: list = field(default_factory=list)


class Effect:
    """Base class of effects (see the module docstring for the contract).

    Subclasses set ``name``, ``kinds``, ``parameters`` and implement
    ``modify`` and ``cards``; ``locations`` and ``describe`` have defaults.
    """

    name = ""
    kinds = ()
    parameters = ()
    #: a short phrase for the report: what the effect is physically
    summary = ""

    def applies_to(self, subject):
        """Whether the effect can act on this subject (e.g. it has SPCs)."""
        return True

    def locations(self, subject):
        """Candidate locations, or None for a global effect."""
        return None

    def null_values(self):
        return {p.name: p.null for p in self.parameters}

    def start_values(self, subject):
        """Starting guesses (dict), possibly depending on the subject."""
        return {p.name: p.start for p in self.parameters}

    def bounds(self, subject):
        """(lower, upper) dicts of the parameter bounds for this subject."""
        return ({p.name: p.lower for p in self.parameters},
                {p.name: p.upper for p in self.parameters})

    def extra_starts(self, subject):
        """Further starting points for a multi-start fit (list of dicts)."""
        return []

    def modify(self, subject, values, location=None):  # pragma: no cover - abstract
        raise NotImplementedError

    def cards(self, deck, subject, values, location=None):  # pragma: no cover - abstract
        raise NotImplementedError

    def describe(self, values, location=None):
        text = ", ".join(f"{p.name} = {values[p.name]:.4g} {p.unit}".rstrip()
                         for p in self.parameters)
        return f"{self.name}: {text}" + (f" at {location}" if location is not None else "")

    def location_json(self, subject, location):
        """The ``location`` object of the JSON report."""
        return {"scope": "global"} if location is None else {"location": location}

    def __repr__(self):
        return f"<effect {self.name}>"


# ---------------------------------------------------------------------------
# helpers shared by the structural effects

def next_element_id(model):
    """An element id above every element id of the model (Nastran element
    ids share one name space: beams, rods, shells, CONM2, CELAS, CMASS, RBE2)."""
    ids = [model.beam_id, model.rod_id, model.shell_id, model.mass_id, model.smass_id,
           model.spring_id, model.rigid_id]
    top = max((int(a.max()) for a in ids if len(a)), default=0)
    return top + 1


def unit_system_of(model):
    """The deck's `UnitSystem` (SI when unknown)."""
    from ...model.units import SYSTEMS
    return SYSTEMS.get(str(model.units).upper(), SYSTEMS["SI"])


def wtmass_of(model):
    try:
        return float(model.param("WTMASS", 1.0))
    except (TypeError, ValueError):
        return 1.0


def as_float_dict(values):
    return {k: float(v) for k, v in values.items()}


def grid_dof_mask(model, dofs):
    """(n_node,) bool: nodes owning any of ``dofs``."""
    mask = np.zeros(model.n_node, bool)
    mask[np.asarray(dofs, np.int64) // 6] = True
    return mask
