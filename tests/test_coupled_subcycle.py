"""Occupant sub-cycling without FE contacts (the vehicle mount only): the
block-start scheme (`CoupledRun._begin_block`, docs/coupled.md "Occupant
sub-cycling").  The block-end scheme applied the occupant's load a block
late; on the thesis sled it pumped the frame, and the run still ended
"complete" with its energy balances inside their tolerances."""
import math
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
THESIS = ROOT / "decks" / "baja-car" / "thesis-sled"
DEMO = ROOT / "decks" / "baja-car"


def _run(deck, ain, subcycle, end, output_dt, dt2ms=None, scheme=None):
    """A `CoupledRun` of ``deck`` + ``ain`` run to ``end`` [s]; returns it and
    the output frames (t, hourglass, internal, occupant clock)."""
    from bajadyn.ain import read_ain
    from bajadyn.coupled.run import CoupledRun
    from bajadyn.explicit.command import (controls_from_model, hourglass_from_model,
                                          rotary_scale_from_model)
    from bajadyn.explicit.prepare import mass_scaling_from_model
    from bajadyn.model.build import build_model
    from bajadyn.occupant.model import build_occupant_model
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = build_model(deck)
        om = build_occupant_model(read_ain(ain))
    ctl = controls_from_model(model, end)
    ctl.output_dt = output_dt
    rs, rcap = rotary_scale_from_model(model)
    ms = mass_scaling_from_model(model, dt2ms, None) if dt2ms else None
    cr = CoupledRun(model, om, ctl, hourglass=hourglass_from_model(model), rotary_scale=rs,
                    rotary_max=rcap, subcycle=subcycle, mass_scaling=ms)
    if scheme is not None:
        cr._start_scheme = scheme
    frames = []
    cr.run(output=lambda c, e: frames.append((c.fst.t, e["hourglass"], e["internal"],
                                              c._t_occ)))
    return cr, np.array(frames)


def test_subcycled_mount_coupling_does_not_pump_the_frame():
    """Thesis sled (loose case), DT2MS 5 us, the occupant every 8 FE cycles
    (40 us), 0.2 s.  Hourglass energy at 0.2 s, measured: lockstep 0.17 J,
    block-start scheme 0.076 J, the block-end scheme 2.7 J (5.8 J at 0.25 s,
    57 J at 0.6 s: growing ~10x per 0.1 s).  Bound 0.5 J: three times
    lockstep's, a fifth of the block-end scheme's."""
    _, fr = _run(THESIS / "sled.dat", THESIS / "loose.ain", 8, 0.2, 0.01, dt2ms=5e-6)
    hg = fr[-1, 1]
    assert hg < 0.5, f"hourglass energy {hg:.3f} J at {fr[-1, 0]:.3f} s (lockstep 0.17 J)"


def test_block_start_scheme_keeps_the_occupant_clock_on_the_output_frames():
    """Coupled demo, ratio 3, output frames that do not fall on block
    boundaries (1.7 ms with the demo's variable step): at every frame the
    occupant's clock is the structure's time plus the block just begun
    (blocks end at the frames; never behind), the scheme is the block-start
    one (no FE contacts), and ratio 3 stays within a few per cent of
    lockstep's occupant kinetic energy."""
    cr, fr = _run(DEMO / "coupled.dat", DEMO / "driver.ain", 3, 0.017, 0.0017)
    assert cr._start_scheme
    assert len(fr) >= 10
    # at a frame (the first cycle of a block) the occupant has stepped over
    # the block just begun: its clock is ahead by that block, never behind
    ahead = fr[1:, 3] - fr[1:, 0]
    assert np.all(ahead >= -1e-12) and np.all(ahead <= 3 * cr.fst.dt_prev * 1.05), ahead
    ke3 = cr.occupant_kinetic()
    cr1, _ = _run(DEMO / "coupled.dat", DEMO / "driver.ain", 1, 0.017, 0.0017)
    ke1 = cr1.occupant_kinetic()
    assert math.isclose(ke3, ke1, rel_tol=0.05), (ke3, ke1)
