"""sdof, paper, hbm: the dimensionless SDOF clutch model of the paper's second half."""

from __future__ import annotations

import argparse
from contextlib import nullcontext
from pathlib import Path
from typing import Any

from ..fsutil import replacing
from ..params import load_params
from . import _study
from ._common import (
    LibDefault,
    UsageError,
    claim_output,
    emit,
    end_progress,
    finite,
    given,
    integer,
    is_given,
    json_arg,
    out_arg,
    param_default,
    positive,
    progress,
    resolve,
    show_default,
    stages,
)

# option (argparse dest) -> SdofParams field
_SDOF_FIELDS = {"eta": "eta", "tp": "Tp", "th": "Th", "gamma_a": "gamma_a", "zeta": "zeta"}
_SDOF_FLAGS = (*_SDOF_FIELDS, "alpha")
ETA = 1.0  # the command's default: a linear spring (SdofParams has none)
HBM_STEPS = 32  # frequencies printed over --omega-range
BRIDGE_ORDER = 2  # --from-config: the engine order of a four-cylinder four-stroke


def _flag(dest: str) -> str:
    return f"--{dest.replace('_', '-')}"


def _sdof_runs(args: argparse.Namespace, formulas: bool) -> list[tuple[Any, float]]:
    """(SdofParams, signed alpha) of every run the flags ask for; ``formulas``: the run's
    Eqs. (46)-(48) are computed too, which hold for an underdamped model only."""
    from ..models.sdof import SdofParams

    flags = [_flag(k) for k in _SDOF_FLAGS if is_given(getattr(args, k))]
    if args.case is not None:
        if flags:  # argparse's groups exclude pairs, not one option against a set
            raise UsageError(f"--case {args.case} takes Table 3's values; drop {flags[0]}")
        return [(c.params, c.alpha) for c in _study.case(args.case, args.direction)]
    if formulas and is_given(args.zeta) and not args.zeta < 1:
        raise UsageError(f"--zeta {args.zeta:g}: must be < 1 (Eqs. 47-48, printed beside the "
                         "sweep, hold for an underdamped clutch only)")
    try:
        p = SdofParams(**{"eta": ETA, **given(args, **{f: k for k, f in _SDOF_FIELDS.items()})})
    except ValueError as exc:  # it names the field: name the flag beside it
        dest = next((k for k, f in _SDOF_FIELDS.items() if str(exc).startswith(f"{f} =")), None)
        raise UsageError(f"{_flag(dest)}: {exc}" if dest else str(exc)) from None
    alpha = resolve(args.alpha)
    signs = {None: (1.0,), "up": (1.0,), "down": (-1.0,), "both": (1.0, -1.0)}[args.direction]
    return [(p, s * alpha) for s in signs]


def cmd_sdof(args: argparse.Namespace) -> None:
    if args.from_config is not None:
        return _sdof_bridge(args)
    if args.order is not None or args.rpm_per_s is not None or is_given(args.ripple_rpm):
        raise UsageError("--order, --rpm-per-s and --ripple-rpm need --from-config")
    runs = _sdof_runs(args, formulas=True)
    if args.plot is not None:
        claim_output(args.plot, args.force, folder=True, flag="--plot")
    out = []
    with replacing(args.plot) if args.plot is not None else nullcontext():
        for i, (p, alpha) in enumerate(runs):
            r = _study.run_sweep(p, alpha, args.omega_start, args.omega_end)
            out.append({**r.to_json(), "formula": _study.formulas_json(p, alpha)})
            if args.plot is not None:
                name = f"sdof_{i:02d}_{r.direction}"
                _study.plot_spectrograms([(name, r)], args.plot / f"{name}_spectrogram.png",
                                         cols=1)
                _study.plot_envelopes([(name, [(name, r)])], args.plot / f"{name}_envelope.png")
    if args.json:
        emit(out[0] if len(out) == 1 else out)
        return
    for o in out:
        f = o["formula"]
        print(f"eta {o['eta']:g} Tp {o['Tp']:g} Th {o['Th']:g} zeta {o['zeta']:g} "
              f"alpha {o['alpha']:+g}: Emax {o['Emax']:.4f} (Eq. 46: {f['Emax']:.4f}), "
              f"Omega_p {o['Omega_p']:.4f} (Eq. {47 if o['alpha'] > 0 else 48}: {f['Omega_p']:.4f})")


def _sdof_bridge(args: argparse.Namespace) -> None:
    extra = (*_SDOF_FLAGS, "direction", "omega_start", "omega_end", "plot")
    if any(is_given(getattr(args, k)) for k in extra):
        raise UsageError("--from-config maps the vehicle and its ramp to the SDOF: drop "
                         "the SDOF parameters, --direction, --omega-start/end and --plot")
    if args.rpm_per_s is None:
        raise UsageError("--from-config needs --rpm-per-s (> 0 run-up, < 0 run-down)")
    res = _study.bridge(load_params(args.from_config), args.order or BRIDGE_ORDER, args.rpm_per_s,
                        **given(args, ripple_rpm="ripple_rpm"))
    out = res.to_json()
    if args.json:
        emit(out)
        return
    s = out["sdof"]
    print(f"SDOF: eta {s['eta']:.4g} Tp {s['Tp']:.4g} Th {s['Th']:.4g} gamma_a {s['gamma_a']:.4g} "
          f"zeta {s['zeta']:.4g} alpha {s['alpha']:+.4g} (vehicle theta_m {s['theta_m_vehicle']:.3f})")
    for key in ("formula", "sdof_sweep", "twodof"):
        o = out[key]
        print(f"{key:11s} Emax {o['Emax_rad']:.4f} rad, amplitude {o['amplitude_rad']:.4f} rad, "
              f"at {o['peak_rpm']:.0f} rpm")


def cmd_paper(args: argparse.Namespace) -> None:
    claim_output(args.out, args.force, folder=True)
    bar = stages(args, _study.STAGES)
    try:
        with replacing(args.out):
            summary = _study.reproduce(args.out, bar)
    finally:
        bar.close()
    if args.json:
        emit(summary)
        return
    print((args.out / "claims.md").read_text(encoding="utf-8"), end="")
    print(f"{summary['runs']} sweeps; written to {args.out}: {', '.join(summary['files'])}")


def cmd_hbm(args: argparse.Namespace) -> None:
    import numpy as np

    if args.fig12 is not None:
        return _hbm_fig12(args)
    if args.steps is not None and args.omega is not None:
        raise UsageError("--steps goes with --omega-range A B, not with --omega")
    omegas: list[float] | np.ndarray  # harmonic_balance takes either (np.asarray)
    if args.omega is not None:
        omegas = [args.omega]
    else:
        lo, hi = resolve(args.omega_range)
        if args.steps is not None and args.steps < 2:
            raise UsageError(f"--steps {args.steps}: must be >= 2")
        omegas = np.linspace(lo, hi, args.steps or HBM_STEPS)
    n_max = args.n_max if is_given(args.n_max) else None
    if n_max is None and args.case is not None:
        n_max = _study.case(args.case)[0].n_max
    eps = given(args, eps_theta="eps", eps_dtheta="eps")
    options = _study.HbmOptions(**({} if n_max is None else {"n_max": n_max}), **eps,
                                **given(args, n_points="points"))  # its ValueError names it
    # each (parameters, direction) once: the sweep rate alpha plays no part in the balance
    runs = dict.fromkeys((p, "up" if a > 0 else "down") for p, a in _sdof_runs(args, False))
    bar = progress(args)  # a continuation takes 4-14 s: count the runs done
    out = []
    try:
        for i, (p, d) in enumerate(runs):
            out.append(_study.harmonic_balance(p, omegas, options, d).to_json())
            if bar is not None:
                bar(i + 1, len(runs))
    finally:
        end_progress(bar)
    if args.json:
        emit(out[0] if len(out) == 1 else out)
        return
    for o in out:
        folds = ", ".join(f"{f['Omega']:.4f}" for f in o["folds"]) or "none"
        print(f"eta {o['eta']:g} Tp {o['Tp']:g} Th {o['Th']:g} zeta {o['zeta']:g} n_max {o['n_max']} "
              f"({o['direction']}); folds at Omega: {folds}")
        print(f"{'Omega':>8s} {'E (45)':>9s} {'mean':>9s}  amplitudes n = 1, 2, 3")
        for q in o["points"]:
            print(f"{q['Omega']:8.4f} {q['E']:9.5f} {q['mean']:9.5f}  "
                  + " ".join(f"{a:8.5f}" for a in q["amplitudes"][:3]))


def _hbm_fig12(args: argparse.Namespace) -> None:
    if args.case is not None or args.omega is not None or is_given(args.omega_range) or any(
            is_given(getattr(args, k)) for k in _SDOF_FLAGS):
        raise UsageError("--fig12 runs Cases 6-9 as Table 3 has them: drop the other options")
    claim_output(args.fig12, args.force, folder=True, flag="--fig12")
    bar = progress(args)
    try:
        runs = _study.compare_cases(progress=bar)
    finally:
        end_progress(bar)
    with replacing(args.fig12):
        path = _study.fig12(args.fig12, runs)
    if args.json:
        emit([r.to_json() for r in runs])
        return
    for r in runs:
        print(f"Case {r.case} run-{r.direction:4s} Emax sweep {r.Emax_sweep:.3f} at {r.Omega_p_sweep:.3f}, "
              f"HBM (45) {r.Emax_eq45:.3f} at {r.Omega_p_eq45:.3f}, HBM Hilbert {r.Emax_hbm_hilbert:.3f} "
              f"at {r.Omega_p_hbm_hilbert:.3f}; max|dE|/Emax {r.max_rel_diff_eq45:.3f} (45), "
              f"{r.max_rel_diff_hilbert:.3f} (Hilbert, rms {r.rms_rel_diff_hilbert:.3f})")
    print(f"written {path}")


def _sdof_param_args(p: argparse.ArgumentParser, case: Any, case_help: str) -> None:
    """--case (into ``case``: a group where it excludes another option) or the SDOF
    parameters one by one (``_sdof_runs`` reads them)."""
    sdof = ("models.sdof", "SdofParams")
    case.add_argument("--case", type=integer, help=case_help)
    p.add_argument("--eta", type=finite,
                   help=f"stage-I / stage-II stiffness ratio in (0, 1] (default {ETA:g})")
    for flag, field, text in (("--tp", "Tp", "preload Tp >= 0"), ("--th", "Th", "hysteresis Th >= 0"),
                              ("--gamma-a", "gamma_a", "excitation amplitude > 0"),
                              ("--zeta", "zeta", "damping ratio >= 0 (sdof: < 1)")):
        p.add_argument(flag, type=finite, default=param_default(*sdof, field),
                       help=f"{text} (default %(default)s)")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sdof", help="sweep the dimensionless SDOF clutch model: Emax, Omega_p")
    source = p.add_mutually_exclusive_group()
    _sdof_param_args(p, source, "Table 3 case (10-13: every member, every alpha)")
    p.add_argument("--alpha", type=positive, default=_study.default("SLOW_ALPHA"),
                   help="|sweep rate| (default %(default)s)")
    p.add_argument("--direction", choices=("up", "down", "both"),
                   help="run-up, run-down or both (default: up; with --case the paper's)")
    ends = LibDefault(lambda: (_study.OMEGA_LOW, _study.OMEGA_HIGH))
    show_default(p.add_argument("--omega-start", type=positive,
                                help="default %(library)s: up from the first, down from the "
                                     "second"), ends)
    show_default(p.add_argument("--omega-end", type=positive,
                                help="default %(library)s: up to the second, down to the "
                                     "first"), ends)
    out_arg(p, "write spectrogram and envelope PNGs into DIR", required=False, flag="--plot",
            metavar="DIR")
    source.add_argument("--from-config", type=Path, metavar="YAML",
                        help="map a vehicle parameter set to the SDOF; compare with the 2DOF model")
    p.add_argument("--order", type=int, choices=(2, 4, 6),
                   help=f"--from-config: engine order (default {BRIDGE_ORDER})")
    p.add_argument("--rpm-per-s", type=finite, help="--from-config: ramp rate (< 0: run-down)")
    p.add_argument("--ripple-rpm", type=positive, default=_study.default("bridge", "ripple_rpm"),
                   help="--from-config: speed ripple at 750 rpm, falling as 1/speed "
                        "(default %(default)s)")
    json_arg(p)
    p.set_defaults(func=cmd_sdof)

    p = sub.add_parser("paper", help="reproduce the SDOF study: Tables 3A-3C, Figs. 8-11, 13-17")
    out_arg(p, "directory for tables and figures")
    json_arg(p)
    p.set_defaults(func=cmd_paper)

    p = sub.add_parser("hbm", help="harmonic balance of the SDOF clutch model (Eqs. 24-45)")
    ends = LibDefault(lambda: (_study.OMEGA_LOW, _study.OMEGA_HIGH))
    _sdof_param_args(p, p, "Table 3 case (6-9: the paper's HBM cases)")
    hbm = ("HbmOptions",)
    p.add_argument("--n-max", type=integer, default=_study.default(*hbm, "n_max"),
                   help="harmonics besides the mean (default: the case's, else %(default)s)")
    p.add_argument("--points", type=integer, default=_study.default(*hbm, "n_points"),
                   help="collocation points per period (N, default %(default)s)")
    p.add_argument("--eps", type=finite, default=_study.default(*hbm, "eps_theta"),
                   help="smoothing half-scale of the preload step and friction sign "
                        "(default %(default)s)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--omega", type=positive, help="one frequency (from the settled response)")
    g.add_argument("--omega-range", type=positive, nargs=2, metavar=("A", "B"),
                   default=ends,
                   help="continuation over A..B (default %(default)s)")
    p.add_argument("--steps", type=integer,
                   help=f"frequencies printed over the range (default {HBM_STEPS})")
    p.add_argument("--direction", choices=("up", "down", "both"),
                   help="which sweep path to read past folds (default: up; with --case the paper's)")
    out_arg(p, "instead: HBM vs the slow sweep for Cases 6-9, DIR/fig12.png and the agreement",
            required=False, flag="--fig12", metavar="DIR")
    json_arg(p)
    p.set_defaults(func=cmd_hbm, alpha=_study.default("SLOW_ALPHA"))  # the balance has none
