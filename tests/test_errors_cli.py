"""One error policy for every command (README "Commands", bajadyn/errors.py).

Every command (check, modal, run deck, run ain, run deck+ain, compare,
diagnose, body, history) is run against every failure class that applies
to it: a missing input, an output whose folder does not exist or is a file
(or is read-only, when not root), a bad deck, a bad manifest, NaN in a data
file, a bad occupant file.  Each must exit 3, print one message that starts
with ``error: `` and names the offending path, print no traceback, and fail
before the work (no numerical kernel is compiled or run: each case takes a
fraction of a second).  Usage errors stay exit 2, with the same ``error:``.
"""
import os
import shutil
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from bajadyn.cli import main

REPO = Path(__file__).resolve().parents[1]
CANTILEVER = REPO / "tests" / "decks" / "modal" / "cantilever_tube.dat"
IMPACT = REPO / "decks" / "baja-frame" / "impact"
DRIVER = REPO / "decks" / "baja-car" / "driver.ain"
SLED_DECK = REPO / "decks" / "baja-car" / "sled.dat"


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Good and bad inputs, and places an output cannot go."""
    root = tmp_path_factory.mktemp("errors")
    f = {"root": root}
    f["deck"] = root / "cantilever.dat"
    shutil.copy(CANTILEVER, f["deck"])
    text = CANTILEVER.read_text()
    f["bad_deck"] = root / "bad.dat"
    f["bad_deck"].write_text(text.replace("GRID,5,,0.4,0.0,0.0", "GRID,5,,0.4,abc,0.0"))
    # the impact test set, its manifest naming our deck; a copy with NaN in one sample
    for name in ("impact", "nan"):
        shutil.copytree(IMPACT, root / name)
        f[name] = root / name / "test.toml"
    csv = root / "nan" / "p1_nose_z.csv"
    lines = csv.read_text().splitlines()
    row = next(i for i, t in enumerate(lines) if t[:1].isdigit()) + 5
    t_value = lines[row].split(",")[0]
    lines[row] = f"{t_value},nan"
    csv.write_text("\n".join(lines) + "\n")
    f["nan_line"] = row + 1
    f["bad_manifest"] = root / "bad.toml"
    f["bad_manifest"].write_text("[test]\nname = 'x'\nkind = 'impact\n")
    f["missing"] = root / "does-not-exist.dat"
    f["ain"] = DRIVER
    f["bad_ain"] = root / "bad.ain"
    f["bad_ain"].write_text("this is not an ATB input file\n")
    f["a_file"] = root / "plain-file"
    f["a_file"].write_text("x")
    f["no_dir"] = f["a_file"] / "out"  # a folder that is a file: cannot be created, even by root
    return f


def _out(f, ext):
    return str(f["no_dir"]) + ext


# (id, arguments, path the message must name); {x} are keys of `files`
CASES = [
    # check
    ("check-missing", ["check", "{missing}"], "{missing}"),
    ("check-bad-deck", ["check", "{bad_deck}"], "{bad_deck}"),
    ("check-unwritable-json", ["check", "{deck}", "--json", "@.json"], "@.json"),
    # modal
    ("modal-missing", ["modal", "{missing}"], "{missing}"),
    ("modal-bad-deck", ["modal", "{bad_deck}"], "{bad_deck}"),
    ("modal-unwritable-h5", ["modal", "{deck}", "-o", "@.h5"], "@.h5"),
    ("modal-unwritable-json", ["modal", "{deck}", "--json", "@.json"], "@.json"),
    # run a deck
    ("run-deck-missing", ["run", "{missing}"], "{missing}"),
    ("run-deck-bad", ["run", "{bad_deck}"], "{bad_deck}"),
    ("run-deck-unwritable", ["run", "{deck}", "-o", "@.h5"], "@.h5"),
    # run an occupant
    ("run-ain-missing", ["run", "{root}/none.ain"], "none.ain"),
    ("run-ain-bad", ["run", "{bad_ain}"], "{bad_ain}"),
    ("run-ain-unwritable", ["run", "{ain}", "-o", "@.h5"], "@.h5"),
    # run coupled
    ("run-coupled-missing-deck", ["run", "{missing}", "{ain}"], "{missing}"),
    ("run-coupled-missing-ain", ["run", str(SLED_DECK), "{root}/none.ain"], "none.ain"),
    ("run-coupled-bad-deck", ["run", "{bad_deck}", "{ain}"], "{bad_deck}"),
    ("run-coupled-bad-ain", ["run", str(SLED_DECK), "{bad_ain}"], "{bad_ain}"),
    ("run-coupled-unwritable", ["run", str(SLED_DECK), "{ain}", "-o", "@.h5"], "@.h5"),
    # compare
    ("compare-missing-manifest", ["compare", "{deck}", "{root}/none.toml"], "none.toml"),
    ("compare-missing-deck", ["compare", "{missing}", "{impact}"], "{missing}"),
    ("compare-bad-deck", ["compare", "{bad_deck}", "{impact}"], "{bad_deck}"),
    ("compare-bad-manifest", ["compare", "{deck}", "{bad_manifest}"], "{bad_manifest}"),
    ("compare-nan", ["compare", "{deck}", "{nan}", "--no-history"], "p1_nose_z.csv"),
    ("compare-unwritable-json", ["compare", "{deck}", "{impact}", "--json", "@.json"], "@.json"),
    ("compare-unwritable-report", ["compare", "{deck}", "{impact}", "--report", "@.html"], "@.html"),
    # diagnose
    ("diagnose-missing-deck", ["diagnose", "{missing}", "{impact}"], "{missing}"),
    ("diagnose-missing-manifest", ["diagnose", "{deck}", "{root}/none.toml"], "none.toml"),
    ("diagnose-bad-deck", ["diagnose", "{bad_deck}", "{impact}"], "{bad_deck}"),
    ("diagnose-bad-manifest", ["diagnose", "{deck}", "{bad_manifest}"], "{bad_manifest}"),
    ("diagnose-nan", ["diagnose", "{deck}", "{nan}"], "p1_nose_z.csv"),
    ("diagnose-unwritable-json", ["diagnose", "{deck}", "{impact}", "--json", "@.json"], "@.json"),
    ("diagnose-unwritable-report", ["diagnose", "{deck}", "{impact}", "--report", "@.html"],
     "@.html"),
    # body
    ("body-unwritable", ["body", "--height", "1.75", "--mass", "75", "-o", "@.txt"], "@.txt"),
    # history
    ("history-missing", ["history", "{root}/none.toml"], "none.toml"),
    ("history-bad-manifest", ["history", "{bad_manifest}"], "{bad_manifest}"),
    ("history-unwritable-png", ["history", "{impact}", "--png", "@.png"], "@.png"),
]


def _fill(text, f):
    return text.replace("@", str(f["no_dir"])).format(**{k: str(v) for k, v in f.items()})


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_every_command_and_failure_class(case, files):
    name, args, names = case
    argv = [_fill(a, files) for a in args]
    start = time.perf_counter()
    res = CliRunner().invoke(main, argv)
    took = time.perf_counter() - start
    err = res.stderr
    assert res.exit_code == 3, f"{name}: exit {res.exit_code}\n{res.output}"
    assert err.startswith("error: "), f"{name}: {err!r}"
    assert err.count("\n") == 1, f"{name}: one line expected: {err!r}"
    assert _fill(names, files) in err, f"{name}: the message does not name the path: {err!r}"
    assert "Traceback" not in res.output and res.exception is None or \
        isinstance(res.exception, SystemExit), f"{name}: {res.exception!r}"
    assert res.stdout == "", f"{name}: printed before failing: {res.stdout!r}"
    # fails before the work: no solve, no fit, no kernel compilation
    assert took < 20, f"{name}: {took:.1f} s before the error"


def test_nan_names_file_line_and_column(files):
    res = CliRunner().invoke(main, ["compare", str(files["deck"]), str(files["nan"]), "--no-history"])
    assert f"p1_nose_z.csv:{files['nan_line']}: column 2 ('a') is nan" in res.stderr, res.stderr


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_output_folder(files, tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        res = CliRunner().invoke(main, ["check", str(files["deck"]), "--json", str(ro / "r.json")])
    finally:
        ro.chmod(0o755)
    assert res.exit_code == 3 and res.stderr.startswith("error: ") and "r.json" in res.stderr


def test_an_oserror_during_the_work_is_an_input_error(files, monkeypatch):
    """An output that fails only when written (disk full, a race) still
    gives exit 3 naming the path, not 'internal error'."""
    import bajadyn.model.check as check_mod

    def boom(report):
        raise OSError(28, "No space left on device", "/full/disk/report.txt")
    monkeypatch.setattr(check_mod, "format_report", boom)
    res = CliRunner().invoke(main, ["check", str(files["deck"])])
    assert res.exit_code == 3, res.output
    assert res.stderr == "error: /full/disk/report.txt: No space left on device\n"


def test_a_bug_is_exit_1(files, monkeypatch):
    import bajadyn.model.check as check_mod

    def boom(report):
        raise ZeroDivisionError("a bug")
    monkeypatch.setattr(check_mod, "format_report", boom)
    res = CliRunner().invoke(main, ["check", str(files["deck"])])
    assert res.exit_code == 1 and res.stderr.startswith("internal error: ZeroDivisionError")


@pytest.mark.parametrize("argv", [["check", "--bogus", "x.dat"], ["modal"], ["run"],
                                  ["diagnose", "a.dat", "t.toml", "--apply", "1"]])
def test_usage_errors_are_exit_2_with_error_word(argv):
    res = CliRunner().invoke(main, argv)
    assert res.exit_code == 2, res.output
    assert "\nerror: " in "\n" + res.stderr and "Error:" not in res.output
    assert "Traceback" not in res.output


def test_quiet_prints_nothing_but_errors(files, tmp_path):
    deck = tmp_path / "unknown.dat"
    deck.write_text(CANTILEVER.read_text().replace("ENDDATA", "XYZZY,1\nENDDATA"))
    loud = CliRunner().invoke(main, ["check", str(deck)])
    assert loud.exit_code == 0 and loud.stdout and "warning: unknown cards" in loud.stderr
    quiet = CliRunner().invoke(main, ["-q", "check", str(deck)])
    assert quiet.exit_code == 0 and quiet.stdout == "" and quiet.stderr == ""
    failed = CliRunner().invoke(main, ["-q", "check", str(files["bad_deck"])])
    assert failed.exit_code == 3 and failed.stderr.startswith("error: ")


@pytest.mark.parametrize("option, value", [("--instrument-dt", "-1"), ("--instrument-dt", "0"),
                                           ("--settle", "0"), ("--subcycle", "0")])
def test_coupled_run_options_out_of_range_are_usage_errors(option, value):
    """Refused by the command line before any deck is read or kernel compiled."""
    from click.testing import CliRunner

    from bajadyn.cli import main

    r = CliRunner().invoke(main, ["run", "a.dat", "b.ain", option, value])
    assert r.exit_code == 2 and f"Invalid value for '{option}'" in r.output, r.output


def test_occupant_run_shorter_than_one_head_sample(tmp_path):
    """A run ending before the head channel's second sample completes (no HIC: one
    sample has no window) instead of a traceback (found in session 11: --end-time 1e-4
    with the .ain's output interval)."""
    import h5py
    out = tmp_path / "short.h5"
    res = CliRunner().invoke(main, ["run", str(DRIVER), "--end-time", "1e-4", "-o", str(out)])
    assert res.exit_code == 0, res.output
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "complete" and "hic15" not in f.attrs
