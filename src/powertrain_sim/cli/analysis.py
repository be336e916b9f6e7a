"""analyze, sweep, compare, identify: recordings and parameter studies of the vehicle."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from ..fsutil import replacing
from ..params import DEFAULT_CONFIG, FIELDS, UNITS, ParamError, load_params
from . import _study
from ._common import (
    UsageError,
    claim_output,
    config_arg,
    emit,
    end_progress,
    finite,
    given,
    input_args,
    integer,
    json_arg,
    non_negative_int,
    out_arg,
    param_default,
    positive,
    positive_int,
    progress,
    stages,
    trace_window,
    window_pair,
)
from .io import input_bag, measurement_args

#: The command's own choices (the library takes any factors): Fig. 6's range, 11 cases.
SWEEP_FACTORS = (0.0, 2.0)
SWEEP_STEPS = 11


def _clim(given_: list[list[str]] | None) -> dict[str, tuple[float, float]]:
    """--clim LOW HIGH [UNIT], repeatable: UNIT one of the spectrograms' units, none: all."""
    from ..report.analyze import SIGNALS

    units = sorted({u for _, _, u in SIGNALS})
    out: dict[str, tuple[float, float]] = {}
    for item in given_ or ():
        text = " ".join(item)
        if len(item) not in (2, 3):
            raise UsageError(f"--clim {text}: give LOW HIGH, or LOW HIGH UNIT")
        try:
            lo, hi = finite(item[0]), finite(item[1])
        except argparse.ArgumentTypeError as exc:
            raise UsageError(f"--clim {text}: {exc}") from None
        unit = item[2] if len(item) == 3 else ""
        if unit and unit not in units:
            raise UsageError(f"--clim {text}: unit '{unit}' is none of {', '.join(units)}")
        if not lo < hi:
            raise UsageError(f"--clim {text}: LOW must be below HIGH")
        out[unit] = (lo, hi)
    return out


def cmd_analyze(args: argparse.Namespace) -> None:
    from ..io import ChannelError
    from ..report.analyze import analyze
    from ..report.views import SpectrumView
    from ..report.write import Views, analysis_json, write_analysis
    from ..signals.spectra import StftSettings

    claim_output(args.out, args.force, folder=True, inputs=(args.bag,))
    stft = StftSettings(**given(args, window_s="stft_window", overlap="stft_overlap",
                                zero_pad="stft_zero_pad"))  # its ValueError names the setting
    view = SpectrumView(fmax=args.fmax, clim=_clim(args.clim), **given(args, db_range="db_range"))
    window = window_pair(args.window) if args.window else None
    bar = stages(args, ("read and analyse", "figures", "report"))
    try:
        with input_bag(args) as bag:  # a measurement file: imported into a temporary bag
            a = dataclasses.replace(analyze(bag, load_params(args.config), window, stft),
                                    bag=str(args.bag))
    except ValueError as exc:  # an empty or too short window
        if window is None or isinstance(exc, (ParamError, ChannelError)):
            raise
        raise UsageError(f"--window {window[0]:g} {window[1]:g}: {exc}") from None
    finally:
        bar.advance()
    v = Views(a, view)
    with replacing(args.out):
        files = write_analysis(a, args.out, view, progress=bar.advance, pngs=not args.no_png)
    bar.close()
    out = {**analysis_json(a, v), "files": [str(f) for f in files]}
    if args.json:
        emit(out)
        return
    m = out["metrics"]
    print(f"{args.bag}: window {a.window[0]:.3f}-{a.window[1]:.3f} s ({a.window_source})"
          + (", run through the model first" if a.estimated else ""))
    for k in ("theta01_dot_max_rpm", "theta01_dot_min_rpm", "theta01_dot_pp_rpm", "t_max_s",
              "rattle_23_pct", "rattle_34_pct", "loss_fraction_23", "loss_fraction_34"):
        print(f"  {k:22s} {m[k]:.6g}")
    print(f"  {'stage_transitions':22s} {out['stage_transitions']['total']}")
    kinds = [e["kind"] for e in out["events"]]
    counts = {k: kinds.count(k) for k in dict.fromkeys(kinds)}
    print(f"  {'events':22s} " + (", ".join(f"{n} {k}{'s' if n > 1 else ''}"
                                            for k, n in counts.items()) or "none"))
    print(f"written: {args.out / 'report.html'} and {len(files) - 1} more files")


def cmd_validate(args: argparse.Namespace) -> None:
    from ..report.validate import TABLE2_KEYS, validate, write_validation

    if not args.bag.exists():
        raise UsageError(f"{args.bag}: no such bag")
    claim_output(args.out, args.force, folder=True, inputs=(args.bag,))
    v = validate(args.bag, load_params(args.config))
    with replacing(args.out):
        files = write_validation(v, args.out)
    out = {**v.to_json(), "files": [str(f) for f in files]}
    if args.json:
        emit(out)
        return
    cols = list(v.tables)
    print(f"{args.bag}: window {v.window[0]:.3f}-{v.window[1]:.3f} s ({v.window_source})")
    print(f"  {'':22s} " + " ".join(f"{c:>10s}" for c in [*cols, "model-meas"]))
    for k in TABLE2_KEYS:
        print(f"  {k:22s} " + " ".join(f"{v.tables[c][k]:10.4g}" for c in cols)
              + f" {v.errors[k]:10.4g}")
    r = out["residual"]
    if r["samples"]:
        print(f"  residual rms {r['rms_rad_s']:.4g} rad/s over {r['samples']} samples")
    print(f"written: {args.out / 'report.html'} and {len(files) - 1} more files")


def cmd_sweep(args: argparse.Namespace) -> None:
    import numpy as np

    from ..report.write import write_sweep

    if args.param not in FIELDS:
        raise UsageError(f"--param: unknown parameter '{args.param}'")
    if args.steps < 2:
        raise UsageError(f"--steps {args.steps}: need at least 2")
    claim_output(args.out, args.force, folder=True)
    params = load_params(args.config)
    trace, window = trace_window(args)
    factors = [float(f) for f in np.linspace(args.factor[0], args.factor[1], args.steps)]
    bar = progress(args)
    try:  # every case's set is validated before any runs
        res = _study.sweep(params, args.param, factors, trace, window, model=args.model,
                           progress=bar)
    except ParamError as exc:
        raise UsageError(f"--factor {args.factor[0]:g} {args.factor[1]:g}: {exc}") from None
    end_progress(bar)
    with replacing(args.out):
        files = write_sweep(res, args.out)
    out = {**res.to_json(), "files": [str(f) for f in files]}
    if args.json:
        emit(out)
        return
    print(f"{'factor':>8s} {'pp (rpm)':>10s} {'rattle_23 (%)':>14s} {'rattle_34 (%)':>14s}")
    for c in out["cases"]:
        print(f"{c['factor']:8.3f} {c['theta01_dot_pp_rpm']:10.1f} {c['rattle_23_pct']:14.2f} "
              f"{c['rattle_34_pct']:14.2f}")
    print(f"correlation(pp, rattle_23) = {out['correlation_pp_rattle_23']}")
    print(f"written: {args.out / 'report.html'}, sweep.png, sweep.json")


def cmd_compare(args: argparse.Namespace) -> None:
    from ..report.write import write_compare

    claim_output(args.out, args.force, folder=True)
    params = load_params(args.config)
    trace, window = trace_window(args)
    bar = progress(args)
    res = _study.compare(params, trace, window, progress=bar)
    end_progress(bar)
    with replacing(args.out):
        files = write_compare(res, params, trace, args.out)
    out = {**res.to_json(), "files": [str(f) for f in files]}
    if args.json:
        emit(out)
        return
    print(f"{'quantity':22s} {'4dof':>10s} {'2dof':>10s} {'2dof-4dof':>10s}")
    for k, d in out["difference_2dof_minus_4dof"].items():
        print(f"{k:22s} {out['4dof'][k]:10.4g} {out['2dof'][k]:10.4g} {d:10.4g}")
    print(f"dtheta01: correlation {out['dtheta01_correlation']:.3f}, "
          f"RMS difference {out['dtheta01_rms_difference_rpm']:.1f} rpm")
    print(f"written: {args.out / 'report.html'} and {len(files) - 1} more files")


def cmd_identify(args: argparse.Namespace) -> None:
    if args.out is not None:
        # --out may be --config itself: it is read before the new file replaces it (a rename)
        claim_output(args.out, args.force, folder=False)
    base = load_params(args.config)
    targets = _study.load_targets(args.targets)
    if args.free:
        bad = [k for k in args.free if k not in FIELDS]
        if bad:
            raise UsageError(f"--free: unknown parameter '{bad[0]}'")
        targets = targets.with_free(tuple(args.free))
    bar = progress(args)
    try:
        result = _study.identify(base, targets, progress=bar,
                                 **given(args, starts="starts", seed="seed"))
    finally:
        end_progress(bar)
    if args.out is not None:
        _study.write_identified(args.config, result, args.out)  # atomic: a rename
    if args.json:
        emit({**result.to_json(), "written": str(args.out) if args.out else None})
        return
    print(f"max frequency error {result.max_frequency_error * 100:.3f} %, "
          f"max eigenvector magnitude error {result.max_shape_error:.3f}")
    for k in result.free:
        print(f"  {k:8s} {getattr(result.params, k):<12.6g} {UNITS[k]}")
    if args.out is not None:
        print(f"written: {args.out}")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("validate", help="the model against a measured hub speed: Table 2 "
                       "measured vs model, residual, its spectrogram, order amplitudes")
    p.add_argument("bag", type=Path, help="a bag with /flywheel/joint_states and "
                   "/clutch_hub/joint_states (e.g. bags/truth_a), or an estimate output of one")
    out_arg(p, "folder for the report and figures")
    config_arg(p)
    json_arg(p)
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("analyze", help="plots, spectrograms, order tracks, metrics and an HTML "
                       "report of a bag")
    p.add_argument("bag", type=Path, help="a driveline recording, a bare flywheel bag, or a "
                   "measurement file (.mf4, .csv) imported on the way")
    out_arg(p, "folder for the report and figures")
    p.add_argument("--window", nargs=2, type=finite, metavar=("T0", "T1"),
                   help="analysis window in s (default: the detected start-up, else all)")
    config_arg(p)
    stft = ("signals.spectra", "StftSettings")
    p.add_argument("--stft-window", type=positive, default=param_default(*stft, "window_s"),
                   help="STFT window (s, default %(default)s)")
    p.add_argument("--stft-overlap", type=finite, default=param_default(*stft, "overlap"),
                   help="STFT overlap, fraction of the window in [0, 1) (default %(default)s)")
    p.add_argument("--stft-zero-pad", type=integer, default=param_default(*stft, "zero_pad"),
                   help="FFT length as a multiple of the window (default %(default)s)")
    measurement_args(p)
    view = ("report.views", "SpectrumView")
    p.add_argument("--fmax", type=positive, help="upper frequency of the spectrograms and the "
                   "Campbell diagram (Hz, default: Nyquist); 0-200 Hz is shown beside it")
    p.add_argument("--db-range", type=positive, default=param_default(*view, "db_range"),
                   help="colour scale: dB below the largest value shown, per unit "
                   "(default %(default)s)")
    p.add_argument("--clim", nargs="+", action="append", metavar="LOW HIGH [UNIT]",
                   help="fixed colour limits in dB (for every unit, or for UNIT: rad/s^2, "
                   "rad/s, m/s), so that two reports compare; repeatable")
    p.add_argument("--no-png", action="store_true",
                   help="no PNG figures: report.html (interactive) and metrics.json only; the "
                   "PNGs take most of an analysis's time")
    json_arg(p)
    p.set_defaults(func=cmd_analyze)

    for name, func, text in (("sweep", cmd_sweep, "metrics against a factor on one parameter "
                              "(Fig. 6), cases in parallel"),
                             ("compare", cmd_compare, "4DOF against the reduced 2DOF model on "
                              "one input (Fig. 7)")):
        p = sub.add_parser(name, help=text)
        config_arg(p)
        if name == "sweep":
            p.add_argument("--param", required=True, help="parameter name, e.g. K_I")
            p.add_argument("--factor", nargs=2, type=finite, default=SWEEP_FACTORS,
                           metavar=("F0", "F1"), help="factor range on the base value")
            p.add_argument("--steps", type=integer, default=SWEEP_STEPS, help="number of cases")
            p.add_argument("--model", choices=("4dof", "2dof"), default="4dof")
        input_args(p)
        out_arg(p, "folder for the figures and tables")
        json_arg(p)
        p.set_defaults(func=func)

    p = sub.add_parser("identify", help="fit parameters to measured natural frequencies")
    config_arg(p)
    p.add_argument("--targets", type=Path, default=DEFAULT_CONFIG.parent / "table1_targets.yaml",
                   help="modal targets YAML (default: config/table1_targets.yaml, Table 1)")
    p.add_argument("--free", nargs="+", metavar="NAME",
                   help="parameters to fit (default: the targets file's list)")
    p.add_argument("--starts", type=positive_int,
                   default=_study.default("identify", "starts"), help="optimiser starts "
                   "(default %(default)s)")
    p.add_argument("--seed", type=non_negative_int, default=_study.default("identify", "seed"),
                   help="of the random starts (default %(default)s)")
    out_arg(p, "write the identified parameter YAML here", required=False)
    json_arg(p)
    p.set_defaults(func=cmd_identify)
