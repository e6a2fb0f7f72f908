"""``moto-vib``: the command line - frf, simulate, validate, report, exposure, sensitivity, diagnose, fleet,
import, export, layout, recover, replay and make-samples; each command a thin wrapper over the package's
functions.

Every error a user can cause ends as one line ``moto-vib: error: ...`` and exit status 2.
"""

# Over 400 lines: every command's parser entry and handler, each a screen or less.
from __future__ import annotations

import argparse
import csv
import io
import os
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from moto_vib_ros.analysis.reference import load_reference
from moto_vib_ros.cli_args import POSITIVE, OneLineParser, error_line, number
from moto_vib_ros.dynamics.blas import one_blas_thread
from moto_vib_ros.dynamics.frequency import default_grid, goodness_of_fit, peak, rider_responses
from moto_vib_ros.errors import MotoVibError
from moto_vib_ros.model import load_model
from moto_vib_ros.model.regimes import require_one_regime
from moto_vib_ros.outputs import json_text, output_folder, write_text_atomic
from moto_vib_ros.progress import reading_progress

# Numeric options, checked on entry (finite, in range): one line and exit 2 otherwise.
FREQUENCY = number("a frequency [Hz]", 0.0, 1e4, open_low=True)
POINTS = number("a number of points", 2, 1e6, integer=True)
DAILY_HOURS = number("a daily exposure [h]", 0.0, 24.0, open_low=True)
SPEED_KMH = number("a speed [km/h]", 0.0, 400.0, open_low=True)
WHEELBASE_M = number("a wheelbase [m]", 0.0, 10.0)
ROWS = number("a number of rows", 0, 1e6, integer=True)
FACTOR = number("a factor", 0.0, 1e3)
WORKERS = number("a number of worker processes", 1, 256, integer=True)
FRF_COLUMNS = ("freq_hz", "sth_mag", "sth_phase_deg", "am_mag", "am_phase_deg", "dpmi_mag", "dpmi_phase_deg")


class CliError(MotoVibError):
    """A user error to report in one line."""


def _grid(args: argparse.Namespace) -> np.ndarray:
    if args.f_min <= 0 or args.f_max <= args.f_min or args.points < 2:
        raise CliError(f"frequency grid: expected 0 < --f-min < --f-max and --points >= 2, got "
                       f"{args.f_min}, {args.f_max}, {args.points}")
    return default_grid(args.f_min, args.f_max, args.points) if args.log else np.linspace(
        args.f_min, args.f_max, args.points)


def _standard_references(args: argparse.Namespace) -> list[str]:
    """The shipped ISO 5982:2001 Annex C STH curve, unless ``--no-standard-reference``."""
    if args.no_standard_reference:
        return []
    from moto_vib_ros.analysis.standards import ISO5982_FILE
    from moto_vib_ros.model import package_share

    return [str(package_share() / "config" / "references" / ISO5982_FILE)]


def cmd_frf(args: argparse.Namespace) -> int:
    """Frequency responses STH, AM, DPMI of a model: frf.csv, figures, summary.json."""
    from moto_vib_ros.analysis.figures import plot_response
    from moto_vib_ros.analysis.standards import ISO5982_BAND_HZ, iso5982_sth

    model = require_one_regime(load_model(args.model), "frf (the frequency responses of one model)")
    f = _grid(args)
    resp = rider_responses(model, f)
    out = Path(args.out)
    with output_folder(out) as stage:  # written whole at the end, one run at a time
        curves = {"sth": resp.sth, "am": resp.am, "dpmi": resp.dpmi}
        with open(stage / "frf.csv", "w", newline="") as fh:  # provenance in summary.json: no comment line
            w = csv.writer(fh)
            iso = not args.no_standard_reference  # ISO 5982 Annex C's STH beside the model's, in its band
            w.writerow(FRF_COLUMNS + (("iso5982_sth_mag",) if iso else ()))
            cols = [f] + [x for q in ("sth", "am", "dpmi") for x in (curves[q].magnitude, curves[q].phase_deg)]
            iso_mag = iso5982_sth(f).magnitude
            in_band = (f >= ISO5982_BAND_HZ[0] - 1e-9) & (f <= ISO5982_BAND_HZ[1] + 1e-9)
            for i, row in enumerate(zip(*cols, strict=True)):
                w.writerow([f"{v:.10g}" for v in row] + ([f"{iso_mag[i]:.10g}" if in_band[i] else ""] if iso else []))
        refs = [load_reference(p) for p in [*_standard_references(args), *(args.reference or [])]]
        summary: dict[str, object] = {"model": model.name, "model_file": args.model or "default paper model",
                                      "n_frequencies": int(f.size),
                                      "linearisation": list(resp.linearisation)}
        for q, r in curves.items():
            pf, pm = peak(r)
            summary[q] = {"peak_hz": pf, "peak_magnitude": pm, "unit": r.unit}
            fits = {}
            for ref in refs:
                c = ref.curves.get(q)
                if c is not None and c.freq_hz.size >= 3:
                    model_at = np.abs(getattr(rider_responses(model, c.freq_hz), q).value)
                    fits[ref.label] = goodness_of_fit(c.magnitude, model_at)
            if fits:
                summary[q]["goodness_of_fit_eq18"] = fits  # type: ignore[index]
            plot_response(q, [(f"model: {model.name}", r)], refs, stage / f"{q}.png")
        (stage / "summary.json").write_text(json_text(summary))
    print(f"wrote {out / 'frf.csv'} ({f.size} frequencies) and sth.png, am.png, dpmi.png")
    for note in resp.linearisation:
        print(f"  frequency domain: {note}")
    for q in ("sth", "am", "dpmi"):
        s = summary[q]
        print(f"  {q.upper():4s} peak {s['peak_magnitude']:.4g} {s['unit']} at {s['peak_hz']:.3f} Hz")  # type: ignore[index]
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    """Simulate the road-driven model (with its effects) on a CSV of t, road_front[, road_rear] (m)."""
    from moto_vib_ros.dynamics.nonlinear import simulate_model

    if Path(args.out).resolve() == Path(args.input).resolve():
        raise CliError(f"--out {args.out}: is the input CSV; expected another file (the input is never overwritten)")
    model = load_model(args.model)
    try:
        data = np.genfromtxt(args.input, delimiter=",", names=True, comments="#")
    except (OSError, ValueError) as exc:
        raise CliError(f"{args.input}: cannot read input CSV ({exc})") from None
    names = data.dtype.names or ()
    if "t" not in names or "road_front" not in names:
        raise CliError(f"{args.input}: header {names}: expected columns t, road_front[, road_rear] (s, m)")
    for name in ("road_front", "road_rear"):
        if name in names:
            _check_road_column(args.input, name, np.atleast_1d(data[name]))
    # without a rear column the model's input stage gives the rear road (its wheelbase delay, or none)
    u = np.column_stack([data["road_front"], data["road_rear"]]) if "road_rear" in names else data["road_front"]
    res = simulate_model(model, data["t"], u, outputs=args.outputs)
    header = ",".join(("t", *res.output_names))
    buf = io.StringIO()
    np.savetxt(buf, np.column_stack([res.t, res.y]), delimiter=",", header=header, comments="")
    write_text_atomic(args.out, buf.getvalue())
    print(f"wrote {args.out}: {res.t.size} samples, outputs {', '.join(res.output_names)}")
    return 0


def _check_road_column(path: str, name: str, z: np.ndarray) -> None:
    """Refuse a road column that is not a displacement in metres: the live gate's range about its median."""
    from moto_vib_ros.dsp.conditioning import ROAD_LIMIT_M

    finite = np.isfinite(z)
    if not finite.all():
        raise CliError(f"{path}: {name} has {np.count_nonzero(~finite)} empty or non-finite values (first at row "
                       f"{int(np.argmin(finite)) + 1}); expected a road displacement at every time")
    off = np.abs(z - np.median(z))
    if z.size and off.max() > ROAD_LIMIT_M:
        k = int(np.argmax(off))
        raise CliError(f"{path}: {name} is {z[k]:.6g} at row {k + 1}, {off[k]:.3g} from its median; expected a "
                       f"road displacement in m within {ROAD_LIMIT_M} m of its median (a profile in mm?)")


def cmd_report(args: argparse.Namespace) -> int:
    """Figures and tables of a recorded session."""
    from moto_vib_ros.analysis.report import make_report

    model = require_one_regime(load_model(args.model), "report (the model's analytic spectra)") if args.model else None
    s = make_report(args.bag, args.out, model)
    print(f"wrote {Path(args.out) / 'report.md'}")
    for k, c in s.get("running_spectra", {}).items():
        err = c["max_rel_error"]
        print(f"  running {k:13s}: {c['coherent_bins']}/{c['bins']} coherent bins, max rel. error vs analytic "
              + ("-" if err is None else f"{err:.3f}"))
    if "final_nrmse" in s:
        n = s["final_nrmse"]
        print(f"  running NRMSE: seat {n['seat']:.3f}, head {n['head']:.3f}, force {n['force']:.3f}")
    return 0


def cmd_exposure(args: argparse.Namespace) -> int:
    """ISO 2631-1 whole-body vibration exposure of a ride."""
    from moto_vib_ros.analysis.exposure import make_exposure_report

    if args.daily_hours <= 0:
        raise CliError(f"--daily-hours: got {args.daily_hours}, expected > 0")
    res = make_exposure_report(args.bag, args.out, args.topic, args.daily_hours * 3600.0)
    off = res["offline"]
    print(f"wrote {Path(args.out) / 'exposure.json'}: a_w {off['aw_rms']:.4f} m/s^2, MTVV {off['mtvv']:.4f}, "
          f"VDV {off['vdv']:.4f} m/s^1.75, A(8) {off['a8']:.4f} m/s^2")
    for side in ("measured", "predicted"):
        if f"live_{side}" in res:
            print(f"  live node ({side}): A(8) {res[f'live_{side}']['a8']:.4f} m/s^2")
    return 0


def cmd_sensitivity(args: argparse.Namespace) -> int:
    """Rank parameters by elasticity on a metric; optionally optimise some within bounds."""
    from moto_vib_ros.dynamics.frequency import rider_responses
    from moto_vib_ros.dynamics.sensitivity import (
        RoadExcitation,
        elasticities,
        get_parameter,
        metric_and_gradient,
        optimise,
    )
    from moto_vib_ros.model import save_model

    model = require_one_regime(load_model(args.model), "sensitivity (the elasticities of one model)")
    ride = RoadExcitation(args.road_class, args.speed_kmh / 3.6, args.wheelbase_m)
    linearisation = list(rider_responses(model, [1.0]).linearisation)
    for note in linearisation:
        print(f"frequency domain: {note}")
    rows = elasticities(model, args.metric, args.params, ride)
    value = metric_and_gradient(model, args.metric, [], ride)[0]
    print(f"{args.metric} = {value:.6g}")
    print(f"elasticity of {args.metric} ((dM/dp) p/M; +0.1 means +1 % of the parameter gives +0.1 % of the metric)")
    for name, e, v in rows[: args.top]:
        print(f"  {name:28s} {e:+9.4f}   (value {v:g})")
    result: dict[str, object] = {"metric": args.metric, "value": value,
                                 "linearisation": linearisation, "elasticities": [
        {"parameter": n, "elasticity": e, "value": v} for n, e, v in rows]}
    if args.optimise:
        lo, hi = args.bounds_factor
        bounds = [(get_parameter(model, p) * lo, get_parameter(model, p) * hi) for p in args.optimise]
        opt = optimise(model, args.metric, args.optimise, bounds, ride)
        change = 100 * (opt.after / opt.before - 1)
        print(f"optimised {args.metric}: {opt.before:.5g} -> {opt.after:.5g} ({change:+.1f} %)"
              f"{'' if opt.success else ' (optimiser: ' + opt.message + ')'}")
        for name, (b, a) in opt.parameters.items():
            print(f"  {name:28s} {b:g} -> {a:g}")
        result["optimisation"] = {"before": opt.before, "after": opt.after, "parameters": opt.parameters,
                                  "bounds": dict(zip(args.optimise, bounds, strict=True)), "success": opt.success}
    if args.out:
        with output_folder(args.out) as stage:
            if args.optimise:
                save_model(opt.model, stage / "optimised_model.yaml")
                print(f"wrote {Path(args.out) / 'optimised_model.yaml'}")
            (stage / "sensitivity.json").write_text(json_text(result))
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    """Measured STH/AM/DPMI of a bag vs the model and reference curves."""
    from moto_vib_ros.analysis.validate import make_validation_report

    model = load_model(args.model)
    refs = [*_standard_references(args), *(args.reference or [])]
    if not args.no_paper_reference:
        from moto_vib_ros.model import package_share

        refs.insert(0, str(package_share() / "config" / "references" / "paper_text_experimental_points.csv"))
    res = make_validation_report(args.bag, args.out, model, refs)
    print(f"wrote {Path(args.out) / 'validation.json'} and report.md")
    for part in res.get("regimes") or [res]:
        if "from_s" in part:
            print(f"  from {part['from_s']:g} s: {', '.join(part['effects']) or 'the model without its timed effects'}")
        for q, e in part["quantities"].items():
            eps = e["eps_model_vs_measured"]
            print(f"  {q.upper():4s} eps model vs measured {'-' if eps is None else f'{eps:.4f}'} "
                  f"({e['coherent_bins']} coherent bins)")
    return 0


def cmd_diagnose(args: argparse.Namespace) -> int:
    """Trace the residual of a ride to a physical effect; write diagnosis.json, report.md, the model."""
    from moto_vib_ros.analysis.diagnose import make_diagnosis_report

    model = load_model(args.model)
    window = None if args.start is None and args.duration is None else (args.start or 0.0, args.duration)
    res = make_diagnosis_report(args.bag, args.out, model, args.model, show_progress=not args.quiet, window=window,
                                figures=not args.no_figures)
    b, a = res["error_before"], res["error_after"]
    print(f"wrote {Path(args.out) / 'diagnosis.json'}, report.md and {res['model']}")
    print(f"  verdict: {res['verdict']}")
    for e in res["effects"]:
        when = "".join(f" {k.removesuffix('_s')} {e[k]:g} s" for k in ("from_s", "until_s") if k in e)
        print(f"  + {e['name']}{when} {e['parameters']}")
    print("  metric        before    after")
    for k in ("seat_nrmse", "head_nrmse", "force_nrmse", "sth_eps", "am_eps"):
        fb = "-" if b.get(k) is None else f"{b[k]:.4f}"
        fa = "-" if a.get(k) is None else f"{a[k]:.4f}"
        print(f"  {k:12s} {fb:>8s} {fa:>8s}")
    return 0


def cmd_fleet(args: argparse.Namespace) -> int:
    """Diagnose every ride under a folder on Dask; fleet.json, fleet.csv, the spread and a consensus model."""
    from moto_vib_ros.analysis.fleet import find_rides, fleet
    from moto_vib_ros.progress import LazyBar

    if args.model:
        load_model(args.model)  # a bad model file is one line here, not one per ride
    total = len(find_rides(args.bag_dir))
    done: list[str] = []

    def arrived(ride: str) -> None:
        done.append(ride)
        bar.update(1, ride)

    try:
        with LazyBar(not args.quiet, total=total, desc="fleet", unit="ride") as bar:
            bar.update(0)
            doc = fleet(args.bag_dir, args.out, args.workers, args.scheduler, args.model, progress=arrived,
                        timeout_s=args.timeout, figures=not args.no_figures)
    except KeyboardInterrupt:  # each ride's results are whole once written: a rerun goes on from there
        print(error_line("moto-vib", f"fleet stopped by Ctrl-C: {len(done)} of {total} rides finished, their "
                         f"results under {Path(args.out) / 'rides'}; run the same command again to go on"),
              file=sys.stderr)
        return 130
    s = doc["summary"]
    print(f"wrote {Path(args.out) / 'fleet.json'}, fleet.csv: {s['rides']} rides, {s['diagnosed']} diagnosed, "
          f"{s['failed']} failed, {s['skipped_as_done']} already done")
    for r in doc["rides"]:
        what = r.get("error") or ", ".join(f"{e['name']}" + (f"({e['target']})" if e["target"] else "")
                                          for e in r["effects"]) or "no effect"
        print(f"  {r['verdict']:24s} {r['bag']}: {what}")
    for e in s["recurring_effects"]:
        print(f"  recurring: {e['name']}" + (f" ({e['target']})" if e["target"] else "") +
              f" in {e['rides']} rides ({e['share']:.0%})")
    if s["consensus_model"]:
        print(f"  consensus model: {s['consensus_model']}")
    return 0


def cmd_import(args: argparse.Namespace) -> int:
    """A lab's logger files into a bag on the topic contract."""
    from moto_vib_ros.recording.lab_import import import_files, load_mapping

    rep = import_files(args.files, [load_mapping(m) for m in args.mapping], args.out, show_progress=not args.quiet)
    print(f"wrote {rep.bag} from {', '.join(rep.files)}")
    for note in rep.notes:
        print(f"  read {note}")
    for topic, n in rep.samples.items():
        skipped = rep.skipped_non_finite.get(topic, 0)
        print(f"  {topic:16s} {n:8d} samples" + (f" ({skipped} empty or non-finite cells left out)" if skipped else ""))
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    """Every numeric topic of a bag as one CSV (or Parquet) table each, with a provenance sidecar."""
    from moto_vib_ros.recording.export import export_bag

    meta = export_bag(args.bag, args.out, args.format, args.all_fields, args.units_in_names)  # --quiet: no bar
    print(f"wrote {len(meta['topics'])} tables and export.json to {args.out}")
    for topic, reason in meta["skipped"].items():
        print(f"  left out {topic}: {reason}")
    return 0


def cmd_layout(args: argparse.Namespace) -> int:
    """The Foxglove layout for a node under a namespace."""
    from moto_vib_ros.live.layout import load_layout, namespaced_layout, valid_namespace

    if not valid_namespace(args.namespace):
        raise CliError(f"--namespace: got {args.namespace!r}, expected a ROS namespace such as /bike1")
    out = Path(args.out)
    if out.exists():
        raise CliError(f"{out}: exists already; expected a new file for the layout (nothing was overwritten)")
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out, json_text(namespaced_layout(load_layout(), args.namespace)) + "\n")
    print(f"wrote {out}: the Foxglove layout for a node under {'/' + args.namespace.strip('/')}")
    return 0


def cmd_recover(args: argparse.Namespace) -> int:
    """Salvage a bag whose writer was killed."""
    from moto_vib_ros.recording.recover import recover_bag

    rep = recover_bag(args.bag)
    for name, f in rep["files"].items():
        line = f"  {name}: {f['status']}, {f['messages']} messages"
        if f["from_partial_chunk"]:
            line += f" ({f['from_partial_chunk']} from a chunk cut short)"
        if f["crc_errors"] or f["bad_chunks"]:
            line += f"; {f['crc_errors']} chunks failed their CRC, {f['bad_chunks']} unreadable: their data is lost"
        if "kept_as" in f:
            line += f"; the original is kept as {f['kept_as']}"
        print(line)
    print(f"recovered {args.bag}: {rep['message_count']} messages, read back with mcap and rosbags"
          + ("; DAMAGED: see above what was lost" if rep["damaged"] else ""))
    return 0


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("moto_vib_ros")
    except PackageNotFoundError:
        return "(source tree)"


# one table of every command and option, in --help's order: long, and read top to bottom
def build_parser() -> argparse.ArgumentParser:
    ap = OneLineParser(prog="moto-vib", description="9-DOF motorcycle-rider vibration model tools")
    ap.add_argument("--version", action="version", version=f"moto-vib {_version()}")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=OneLineParser)

    p = sub.add_parser("frf", help="STH, AM, DPMI frequency responses: frf.csv and figures")
    p.add_argument("--model", help="model YAML (default: the paper's model)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--reference", action="append", help="reference curve CSV (repeatable)")
    p.add_argument("--no-standard-reference", action="store_true",
                   help="leave out the ISO 5982:2001 Annex C seat-to-head transmissibility")
    p.add_argument("--f-min", type=FREQUENCY, default=0.1, help="lowest frequency [Hz] (default 0.1)")
    p.add_argument("--f-max", type=FREQUENCY, default=20.0, help="highest frequency [Hz] (default 20)")
    p.add_argument("--points", type=POINTS, default=400, help="number of frequencies (default 400)")
    p.add_argument("--log", action=argparse.BooleanOptionalAction, default=True, help="log-spaced grid")
    p.set_defaults(func=cmd_frf)

    p = sub.add_parser("simulate", help="time response to a road profile CSV (t, road_front[, road_rear])")
    p.add_argument("input", help="CSV with columns t [s], road_front [m], optional road_rear [m]")
    p.add_argument("--model", help="model YAML (default: the paper's model)")
    p.add_argument("--out", required=True, help="output CSV")
    p.add_argument("--outputs", nargs="+", default=["acc.seat", "acc.head", "seat_force"])
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("report", help="figures and tables of a bag recorded by the node")
    p.add_argument("bag")
    p.add_argument("--out", required=True)
    p.add_argument("--model", help="model YAML the node ran (default: the paper's model)")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("exposure", help="ISO 2631-1 whole-body vibration exposure of a ride (Wk, seat)")
    p.add_argument("bag")
    p.add_argument("--out", required=True)
    p.add_argument("--topic", default="/imu/seat", help="seat acceleration topic (default /imu/seat)")
    p.add_argument("--daily-hours", type=DAILY_HOURS, default=8.0, help="daily exposure time for A(8) [h]")
    p.set_defaults(func=cmd_exposure)

    from moto_vib_ros.dynamics.sensitivity import METRICS

    p = sub.add_parser("sensitivity", help="rank model parameters by elasticity on a metric; optimise some")
    p.add_argument("--model", help="model YAML (default: the paper's model)")
    p.add_argument("--metric", choices=METRICS, default="head_aw")
    p.add_argument("--params", nargs="+", help="parameters (k:<element>, c:<element>, m:<node>; default all)")
    p.add_argument("--road-class", default="C", help="ISO 8608 class for the *_aw metrics (default C)")
    p.add_argument("--speed-kmh", type=SPEED_KMH, default=23.56, help="speed for the *_aw metrics (default 23.56)")
    p.add_argument("--wheelbase-m", type=WHEELBASE_M, default=None,
                   help="rear input delay L/v (default: the model's wheelbase_delay effect, else none, as the paper)")
    p.add_argument("--top", type=ROWS, default=15, help="rows to print")
    p.add_argument("--optimise", nargs="+", help="parameters to optimise, e.g. k:seat_cushion c:seat_cushion")
    p.add_argument("--bounds-factor", nargs=2, type=FACTOR, default=[0.5, 2.0], metavar=("LOW", "HIGH"),
                   help="bounds as factors of the current values (default 0.5 2)")
    p.add_argument("--out", help="folder for sensitivity.json (and optimised_model.yaml)")
    p.set_defaults(func=cmd_sensitivity)

    p = sub.add_parser("validate", help="measured STH/AM/DPMI of a bag vs the model and reference curves")
    p.add_argument("bag")
    p.add_argument("--out", required=True)
    p.add_argument("--model", help="model YAML (default: the paper's model)")
    p.add_argument("--reference", action="append", help="reference curve CSV (repeatable)")
    p.add_argument("--no-paper-reference", action="store_true", help="leave out the paper's stated points")
    p.add_argument("--no-standard-reference", action="store_true",
                   help="leave out the ISO 5982:2001 Annex C seat-to-head transmissibility")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("diagnose", help="trace the model-measurement residual of a bag to a missing physical effect")
    p.add_argument("bag")
    p.add_argument("--out", required=True, help="folder for diagnosis.json, report.md, figures, augmented_model.yaml")
    p.add_argument("--model", help="model YAML (default: the paper's model)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--start", type=number("a start >= 0 s", 0.0), help="diagnose from this many s after the ride's "
                   "first sample (one part of a ride of several)")
    p.add_argument("--duration", type=POSITIVE, help="... for this many s (default: to the end)")
    p.add_argument("--no-figures", action="store_true", help="write no PNGs (the numbers and reports are the same)")
    p.set_defaults(func=cmd_diagnose)

    p = sub.add_parser("fleet", help="diagnose every bag under a folder, one Dask task per ride (needs [fleet])")
    p.add_argument("bag_dir", help="folder holding the rides (rosbag2 folders or .mcap files, at any depth)")
    p.add_argument("--out", required=True, help="folder for fleet.json, fleet.csv, rides/ (a rerun skips rides done)")
    p.add_argument("--workers", type=WORKERS, default=2, help="LocalCluster worker processes (default 2)")
    p.add_argument("--scheduler", help="address of an existing Dask scheduler (tcp:// or tls://) instead")
    p.add_argument("--timeout", type=POSITIVE, default=20.0,
                   help="seconds for the scheduler's connect and handshake (default 20)")
    p.add_argument("--model", help="model YAML (default: the paper's model)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--no-figures", action="store_true", help="no PNGs per ride (fleet_parameters.png is drawn)")
    p.set_defaults(func=cmd_fleet)

    p = sub.add_parser("import", help="a lab's logger files (CSV, TDMS, MDF) into a bag on the topic contract")
    p.add_argument("files", nargs="+", help="logger files: CSV with a header row (any delimiter), TDMS (.tdms) or "
                   "MDF 3/4 (.mf4, .mdf); the binary formats need the [lab] extra")
    p.add_argument("--mapping", action="append", required=True,
                   help="mapping YAML (columns, units, time); one for all files or one per file, in order")
    p.add_argument("--out", required=True, help="the bag folder to create")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_import)

    p = sub.add_parser("export", help="every numeric topic of a bag as CSV (or Parquet) tables")
    p.add_argument("bag")
    p.add_argument("--out", required=True, help="folder to create for the tables and export.json")
    p.add_argument("--format", choices=("csv", "parquet"), default="csv")
    p.add_argument("--all-fields", action="store_true", help="covariances and fields zero throughout too")
    p.add_argument("--units-in-names", action="store_true", help="columns named 'field [unit]'")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("layout", help="the Foxglove layout for a node under a namespace (two bikes, one network)")
    p.add_argument("--namespace", required=True, help="the node's namespace, e.g. /bike1")
    p.add_argument("--out", required=True, help="the layout file to write (JSON, new)")
    p.set_defaults(func=cmd_layout)

    p = sub.add_parser("recover", help="make a bag whose writer died readable again")
    p.add_argument("bag")
    p.set_defaults(func=cmd_recover)

    # Commands with their own argument parsers (and, for replay, rclpy).
    for name, helptext in (("replay", "publish a bag with its original timing and /clock (needs rclpy)"),
                           ("make-samples", "write the SYNTHETIC sample bags")):
        p = sub.add_parser(name, help=helptext, add_help=False)
        p.add_argument("rest", nargs=argparse.REMAINDER)
        p.set_defaults(func=None, delegate=name)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    ap = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in ("replay", "make-samples"):
        if argv[0] == "replay":
            from moto_vib_ros.ros.replay import main as delegate
        else:
            from moto_vib_ros.synthetic.sample_bags import main as delegate
        return int(delegate(argv[1:]))
    args = ap.parse_args(argv)
    try:
        with reading_progress(not getattr(args, "quiet", False)), one_blas_thread():  # a bar per bag read;
            return int(args.func(args))  # one BLAS thread: the model's matrices are small (dynamics/blas.py)
    except MotoVibError as exc:  # a user's error; anything else is a bug, and a traceback says where
        print(error_line("moto-vib", str(exc)), file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C: one line, the shell's status for SIGINT
        print(error_line("moto-vib", f"{argv[0]} stopped by Ctrl-C before it finished"), file=sys.stderr)
        return 130
    except BrokenPipeError:  # stdout closed by the reader (| head): say so once, on stderr
        sys.stdout = open(os.devnull, "w")  # the interpreter's final flush must not fail again
        print(error_line("moto-vib", "standard output was closed (a broken pipe) before the summary was printed"),
              file=sys.stderr)
        return 2
    except OSError as exc:  # a place that cannot be read or written: read-only, full, a file where a folder goes
        print(error_line("moto-vib", os_error_line(exc, getattr(args, "out", None))), file=sys.stderr)
        return 2


def os_error_line(exc: OSError, out: str | None) -> str:
    """One line for an OSError: the path it came from (the output place when the error names none)."""
    where = exc.filename or out or "a file of this run"
    second = f" -> {exc.filename2}" if exc.filename2 else ""
    reason = exc.strerror or str(exc) or type(exc).__name__
    return f"{where}{second}: {reason}; expected readable inputs and a writable place with free space"


if __name__ == "__main__":
    sys.exit(main())
