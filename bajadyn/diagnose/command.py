"""The ``bajadyn diagnose`` command (registered by ``bajadyn/cli.py``).

``bajadyn diagnose MODEL test.toml [--effects a,b] [--workers N]
[--scheduler tcp://HOST:PORT] [--json FILE] [--report FILE.html]
[--apply K -o fixed.dat]``

MODEL is a deck (``.dat``).  The command solves its modes, fits every
structural effect (or those named by ``--effects``) to the test, prints
the ranking (text), writes the JSON of docs/diagnose.md with ``--json`` (``-``
= stdout), writes the HTML page of `report.write_html` with ``--report``
(the ranking, before/after overlays of the top effects, and the baseline's
compare report), and with ``--apply K -o fixed.dat`` writes the deck with the
rank-K effect added as cards.  Fits run on ``--workers N`` local
processes (default 1: in this process) or on a Dask scheduler
(``--scheduler``, the optional extra ``bajadyn[dask]``).  User errors exit
with the code of their `BajadynError` class and a one-line message.
"""
import json
import os
import sys
import time

import click

from ..errors import BajadynError, InputError


class _CommandError(click.ClickException):
    def __init__(self, err):
        super().__init__(str(err))
        self.exit_code = getattr(err, "exit_code", 1)


def run_diagnosis(model_path, manifest_path, effects=None, workers=1, scheduler=None,
                  progress=None, report=False):
    """The `Diagnosis` of a deck against a manifest (the command without I/O).

    ``progress``: a bar on stderr (default: when stderr is a terminal).
    ``report``: also the full comparisons (channel ratings, spectra) of the
    effects the HTML report shows (`report.shown_entries`); without it each
    fitted effect gets compare's modal error and mode table only."""
    from ..compare.run import compare_model
    from ..measure.manifest import load_manifest
    from ..measure.signals_io import check_data
    from .core import diagnose_modal
    from .executors import open_executor, single_threaded
    from .fit import load_subject
    from .registry import select_effects
    from .target import target_from_identification, target_from_manifest

    if not os.path.isfile(model_path):
        raise InputError(f"{model_path}: no such deck")
    if str(model_path).lower().endswith((".h5", ".ain")):
        raise InputError(f"{model_path}: give the deck (.dat); results and occupant files "
                         "are not diagnosed yet")
    manifest = load_manifest(manifest_path)
    check_data(manifest)  # bad samples fail before any fit
    kind = manifest.test.kind
    if kind == "transient":
        select_effects(effects, kind)  # raises: no transient effect is implemented yet
    chosen = select_effects(effects, kind)
    path = os.path.abspath(model_path)
    base_result = None
    t0 = time.perf_counter()
    if kind == "impact" and not manifest.frequencies and manifest.channels:
        # records only: fit the modes compare identifies in them (paired by likelihood on
        # compare's similarities; the errors reported are compare's);
        # one BLAS thread (the identification's small eigenproblems ran 6x slower with
        # OpenBLAS threads on a loaded 2-core machine)
        with single_threaded():
            base_result = compare_model(load_subject(path).model, manifest)
        target = target_from_identification(base_result, manifest)
    else:
        target = target_from_manifest(manifest)
    t1 = time.perf_counter()
    with open_executor(workers, scheduler) as executor:
        t2 = time.perf_counter()
        diagnosis = diagnose_modal(path, target, chosen, executor, progress=progress)
        t3 = time.perf_counter()
        with single_threaded():
            diagnosis = with_compare_errors(diagnosis, path, manifest, base_result, executor)
            if report:
                with_full_compares(diagnosis, path, manifest, executor)
        t4 = time.perf_counter()
    diagnosis.timings = {"measured modes (compare of the baseline when records only)": t1 - t0,
                         "executor start": t2 - t1, **diagnosis.timings,
                         "compare's error of each fitted effect": t4 - t3,
                         "executor shutdown": time.perf_counter() - t4}
    return diagnosis


def compare_fitted(model_path, manifest_path, effect, values, location, f_max, n_guess,
                   identification=None, modal_only=False):
    """`compare_model` of the deck with one fitted effect (a task for the executor:
    module level, small arguments; the worker reads and caches the deck).
    ``identification``, ``modal_only``: as `compare_model` (the baseline's
    identification of the records; the modal error and mode table only)."""
    from ..compare.run import compare_model
    from ..measure.manifest import load_manifest
    from .evaluate import modes_below
    from .executors import worker_init
    from .fit import load_subject
    worker_init()
    changed = effect.modify(load_subject(model_path), values, location).model
    # the modes compare would solve (every one below its f_max), by one Lanczos run
    modes = modes_below(changed, f_max, n_guess) if f_max else None
    return compare_model(changed, load_manifest(manifest_path), modes=modes,
                         identification=identification, modal_only=modal_only)


def with_compare_errors(diagnosis, model_path, manifest, base_result=None, executor=None):
    """Report the errors exactly as `bajadyn compare` computes them.

    The fit pairs and weighs modes on its own basis (target.py); the numbers
    a user compares with `compare` and `history` must be compare's, so the
    baseline and every fitted effect are run through `compare_model` once
    more (one modal solution each).  Those comparisons reuse the baseline's
    identification of the records (they depend on the records only) and
    compute the modal error and mode table only (``modal_only``: the channel
    ratings were 80 % of a comparison's time); `with_full_compares` adds the
    whole comparison for the effects the HTML report shows.  The results are
    kept (``diagnosis.baseline_compare``, ``entry.compare``).  The fitted
    effects' comparisons run on ``executor`` (default: in this process)."""
    from ..compare.run import compare_model, deck_hash
    from .executors import SerialExecutor
    from .fit import load_subject

    subject = load_subject(model_path)
    if base_result is None:
        base_result = compare_model(subject.model, manifest)
    base_result.model, base_result.model_hash = str(model_path), deck_hash(model_path)
    base = float(base_result.error)
    diagnosis.baseline_error = base
    diagnosis.baseline_compare = base_result
    f_max = (base_result.settings or {}).get("f_max_hz")
    n_guess = len(base_result.model_frequencies) + 8
    executor = executor or SerialExecutor()
    ident = getattr(base_result, "identification", None)
    futures = [executor.submit(compare_fitted, str(model_path), str(manifest.path), entry.effect,
                               entry.values, entry.location, f_max, n_guess, ident, True)
               for entry in diagnosis.entries]
    for entry, future in zip(diagnosis.entries, futures):
        entry.compare = future.result()
        entry.compare.model = f"{model_path} with {entry.name} (fitted)"
        entry.error = float(entry.compare.error)
        entry.explained = 1.0 - entry.error / base if base > 0 else 0.0
        if entry.better and entry.error >= base:
            # the fit's basis saw a fall that compare's pairing does not: not a finding
            entry.significant = entry.better = False
            entry.why += (f"; but with compare's pairing the error does not fall ({base:.4g} -> "
                          f"{entry.error:.4g}), so it is not counted as significant")
    return diagnosis


def with_full_compares(diagnosis, model_path, manifest, executor=None):
    """Replace the modal-only comparison of each effect the HTML report shows
    (`report.shown_entries`) by the whole comparison (channel ratings,
    spectra, unpaired-mode detail) of the same fitted model; its error is the
    same number."""
    from .executors import SerialExecutor
    from .report import shown_entries

    base = diagnosis.baseline_compare
    f_max = (base.settings or {}).get("f_max_hz")
    n_guess = len(base.model_frequencies) + 8
    executor = executor or SerialExecutor()
    shown = shown_entries(diagnosis)
    futures = [executor.submit(compare_fitted, str(model_path), str(manifest.path), e.effect,
                               e.values, e.location, f_max, n_guess, base.identification, False)
               for e in shown]
    for entry, future in zip(shown, futures):
        label = entry.compare.model
        entry.compare = future.result()
        entry.compare.model = label
    return diagnosis


def echo_diagnosis(d, format_text, json_out, report_out, write_report):
    """Print a diagnosis (modal or transient): its JSON on stdout for
    ``--json -``, else its text and, with ``--json FILE``, the JSON there;
    then ``write_report()`` when ``--report`` names a file."""
    data = d.to_json()
    if json_out == "-":
        click.echo(json.dumps(data, indent=2))
    else:
        click.echo("\n".join(format_text(d)))
        if json_out:
            with open(json_out, "w", encoding="utf-8") as fh:
                json.dump(data, fh, indent=2)
    if report_out:
        write_report()
        click.echo(f"report: {report_out}", err=json_out == "-")


@click.command("diagnose")
@click.argument("inputs", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--effects", help="Comma-separated effect names (default: every effect for the test's kind).")
@click.option("--workers", type=click.IntRange(min=1), default=1, show_default=True,
              help="Local worker processes for the fits.")
@click.option("--scheduler", metavar="URL", help="Dask scheduler address (tcp://HOST:PORT); "
              "needs the extra bajadyn[dask].")
@click.option("--json", "json_out", type=click.Path(dir_okay=False, allow_dash=True),
              help="Write the diagnosis as JSON to FILE ('-' for stdout).")
@click.option("--report", "report_out", type=click.Path(dir_okay=False),
              help="Write a self-contained HTML page: the ranking, before/after overlays of "
                   "the top effects, and the baseline's compare report.")
@click.option("--apply", "apply_rank", type=click.IntRange(min=1), metavar="K",
              help="Write the deck with the rank-K effect added (needs -o).")
@click.option("-o", "--output", type=click.Path(dir_okay=False), help="Deck written by --apply.")
@click.option("--ain-out", type=click.Path(dir_okay=False),
              help="Occupant file written by --apply (transient tests).")
@click.option("--end-time", type=float, help="End time of transient runs [s].")
def diagnose(inputs, effects, workers, scheduler, json_out, report_out, apply_rank,
             output, ain_out, end_time):
    """Rank the physical effects missing from MODEL that best explain TEST.

    INPUTS: MODEL.dat TEST.toml, or for a transient (sled) test
    [MODEL.dat] OCC.ain TEST.toml (coupled, or occupant-only runs)."""
    names = [n.strip() for n in effects.split(",") if n.strip()] if effects else None
    from .transient_command import is_transient_call
    if is_transient_call(inputs):
        from .transient_command import run_transient_command
        try:
            run_transient_command(inputs, names, workers, scheduler, json_out, apply_rank,
                                  output, ain_out, end_time, report_out)
        except BajadynError as err:
            raise _CommandError(err) from None
        except OSError as err:
            raise _CommandError(InputError(str(err))) from None
        return
    if len(inputs) != 2:
        raise click.UsageError("expected MODEL.dat TEST.toml (or [MODEL.dat] OCC.ain TEST.toml)")
    model, test = inputs
    if ain_out:
        raise click.UsageError("--ain-out goes with an occupant file (.ain) input")
    if apply_rank is not None and not output:
        raise click.UsageError("--apply K needs -o FILE")
    if output and apply_rank is None:
        raise click.UsageError("-o is the deck written by --apply K")
    try:
        d = run_diagnosis(model, test, names, workers, scheduler, report=bool(report_out))
        from .report import format_text, write_html
        echo_diagnosis(d, format_text, json_out, report_out, lambda: write_html(d, report_out))
        if apply_rank is not None:
            from .apply import apply_ranked
            apply_ranked(model, d, apply_rank, output)
            e = d.entries[apply_rank - 1]
            click.echo(f"wrote {output}: {e.effect.describe(e.values, e.location)}"
                       + ("" if e.significant else " (not significant)"),
                       err=json_out == "-")
    except BajadynError as err:
        raise _CommandError(err) from None
    except OSError as err:
        raise _CommandError(InputError(str(err))) from None


if __name__ == "__main__":  # pragma: no cover
    sys.exit(diagnose())
