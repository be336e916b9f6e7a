"""Table 3 data, Eqs. (46)-(48), the claim checks, the dimensional bridge and the CLI."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from powertrain_sim.cli import main
from powertrain_sim.models.sdof import SdofParams
from powertrain_sim.params import DrivelineParams
from powertrain_sim.signals.inputs import RPM, ramp_trace
from powertrain_sim.study.sdof.bridge import bridge, to_sdof
from powertrain_sim.study.sdof.cases import ALPHA_GRID, case
from powertrain_sim.study.sdof.formulas import emax_formula, omega_p_formula
from powertrain_sim.study.sdof.grid import GridRow
from powertrain_sim.study.sdof.reproduce import evaluate_claims, write_tables

# --- Table 3 ------------------------------------------------------------------------------


def test_table3_cases() -> None:
    (c6,) = case(6)
    assert (c6.params.eta, c6.params.zeta, c6.alpha, c6.direction, c6.n_max) == (0.3, 0.015, 0.001,
                                                                                  "up", 8)
    (c7,) = case(7)
    assert (c7.params.zeta, c7.alpha, c7.direction) == (0.075, -0.001, "down")
    runs = case(10)
    assert len(runs) == 3 * len(ALPHA_GRID) * 2
    assert {r.params.Th for r in runs} == {0.0, 0.05, 0.1}
    assert {abs(r.alpha) for r in runs} == set(ALPHA_GRID)
    assert {(r.direction, r.alpha > 0) for r in runs} == {("up", True), ("down", False)}
    assert {r.direction for r in case(13)} == {"down"} and len(case(13)) == 4 * len(ALPHA_GRID)
    assert all(r.params.gamma_a == 0.2 and r.params.gamma_m == r.params.eta
               for n in range(1, 14) for r in case(n))
    assert [r.direction for r in case(1, "down")] == ["down"]
    with pytest.raises(ValueError):
        case(14)
    with pytest.raises(ValueError):
        case(1, "sideways")


# --- Eqs. (46)-(48) -----------------------------------------------------------------------


def test_emax_formula_limits() -> None:
    p = SdofParams(eta=1.0, zeta=0.03, Th=0.0)
    # alpha -> 0: the steady resonance gamma_a / (2 zeta) above theta_m
    assert emax_formula(p, 1e-14) == pytest.approx(1.0 + 0.2 / 0.06, rel=1e-5)
    # zeta -> 0: sqrt(2) gamma_a / sqrt(|alpha|), either direction
    p0 = SdofParams(eta=1.0, zeta=0.0)
    assert emax_formula(p0, -0.01) - 1.0 == pytest.approx(math.sqrt(2.0) * 0.2 / 0.1)
    # hysteresis removes Th/2 of the forcing
    ph = SdofParams(eta=1.0, zeta=0.03, Th=0.1)
    assert (emax_formula(ph, 0.01) - 1.0) / (emax_formula(p, 0.01) - 1.0) == pytest.approx(0.15 / 0.2)


def test_omega_p_formula_groupings() -> None:
    for eta in (0.1, 0.5, 1.0):
        p = SdofParams(eta=eta, zeta=0.03)
        k = math.sqrt((1 + eta) / 2)
        shift = math.sqrt(2 * (math.pi - 1) * 0.01 + 0.03**2)
        up, down = omega_p_formula(p, 0.01), omega_p_formula(p, -0.01)
        assert up - down == pytest.approx(2 * shift)
        assert (up + down) / 2 == pytest.approx(k * math.sqrt(1 - 0.03**2))
        inside = omega_p_formula(p, 0.01, "inside"), omega_p_formula(p, -0.01, "inside")
        assert inside[0] - inside[1] == pytest.approx(2 * k * shift)
    p1 = SdofParams(eta=1.0, zeta=0.03)
    assert omega_p_formula(p1, 0.02, "inside") == pytest.approx(omega_p_formula(p1, 0.02))
    with pytest.raises(ValueError):
        omega_p_formula(p1, 0.02, "around")


# --- claims -------------------------------------------------------------------------------


def _rows(emax, omega_p, formula_error: float = 0.0) -> list[GridRow]:
    """Synthetic rows of Cases 10-13 with Emax, Omega_p given as functions of the row."""
    rows = []
    for n in (10, 11, 12, 13):
        for c in case(n):
            p, a = c.params, c.alpha
            e, w = emax(p, a), omega_p(p, a)
            rows.append(GridRow(n, c.direction, p.eta, p.Tp, p.Th, p.zeta, a, e, w,
                                e * (1 + formula_error), w * (1 + formula_error),
                                w * (1 - formula_error)))
    return rows


def test_claims_follow_the_numbers() -> None:
    # a world where the paper is right: Emax falls with Th only, Omega_p moves with eta only
    def emax(p: SdofParams, a: float) -> float:
        return 3.0 - 5.0 * p.Th - 10.0 * abs(a)

    def omega_p(p: SdofParams, a: float) -> float:
        return math.sqrt((1 + p.eta) / 2) + math.copysign(0.5 * math.sqrt(abs(a)), a)

    claims = evaluate_claims(_rows(emax, omega_p, formula_error=0.02))
    assert all(c.holds for c in claims), [c.text for c in claims if not c.holds]
    # and one where eta raises Emax by 30 % and the formulas are 20 % off
    claims = evaluate_claims(_rows(lambda p, a: emax(p, a) * (1.3 - 0.3 * p.eta), omega_p, 0.2))
    failed = [c.text for c in claims if not c.holds]
    assert any(t.startswith("The stiffness ratio eta does not affect Emax") for t in failed)
    assert any(t.startswith("Eq. (46)") for t in failed)
    assert len([t for t in failed if t.startswith("Eqs. (47)-(48)")]) == 2
    assert not any(t.startswith(("More hysteresis", "Preload", "... nor")) for t in failed)


def test_tables_round_trip(tmp_path: Path) -> None:
    rows = _rows(lambda p, a: 2.0 + p.Th + abs(a), lambda p, a: 1.0 + a, formula_error=0.05)
    write_tables(rows, tmp_path)
    with (tmp_path / "table.csv").open(encoding="utf-8") as fh:
        back = list(csv.DictReader(fh))
    assert len(back) == len(rows)
    for r, b in zip(rows, back, strict=True):
        assert int(b["case"]) == r.case and b["direction"] == r.direction
        assert float(b["Emax"]) == r.Emax and float(b["Emax_error"]) == pytest.approx(0.05)
    md = (tmp_path / "table.md").read_text(encoding="utf-8").splitlines()
    assert len(md) == len(rows) + 2 and md[2].count("|") == md[0].count("|")


# --- dimensional bridge -------------------------------------------------------------------


def test_bridge_round_trip(params: DrivelineParams) -> None:
    for rate in (1500.0, -800.0):
        m = to_sdof(params, 2, rate)
        back = m.vehicle()
        assert back["K_I"] == pytest.approx(params.K_I)
        assert back["K_II_d"] == pytest.approx(params.K_II_d)
        assert back["Tp"] == pytest.approx(params.Tp)
        assert back["H_mean"] == pytest.approx(0.5 * (params.H_I + params.H_II_d))
        assert back["C01"] == pytest.approx(params.C01)
        assert back["rpm_per_s"] == pytest.approx(rate)
        assert math.copysign(1.0, m.alpha) == math.copysign(1.0, rate)
    m = to_sdof(params, 4, 1000.0)
    assert m.engine_rpm(1.0) == pytest.approx(m.omega1 / (4 * RPM))
    with pytest.raises(ValueError):
        to_sdof(params, 2, 0.0)


def test_ramp_trace() -> None:
    tr = ramp_trace(500.0, 1500.0, 2000.0, order=4, ripple_rpm=20.0, settle_s=0.1, rate_hz=5000.0)
    assert tr.t[-1] == pytest.approx(0.6)
    assert tr.omega0.mean() / RPM == pytest.approx((0.1 * 500 + 0.5 * 1000) / 0.6, rel=0.01)
    with pytest.raises(ValueError):
        ramp_trace(500.0, 1500.0, -100.0)
    with pytest.raises(ValueError):
        ramp_trace(500.0, 1500.0, 100.0, order=3)


def test_bridge_reproduces_the_2dof_model_when_the_vehicle_is_the_sdof(params: DrivelineParams) -> None:
    """A vehicle whose damper is the SDOF's (symmetric, no stopper in reach, one hysteresis
    height) and whose mean load during the ramp puts the damper at the I/II boundary:
    the 2DOF simulation and the SDOF sweep must agree in physical units."""
    rate = 1000.0
    inertia = params.I_reduced
    w1 = math.sqrt(params.K_II_d / inertia)
    v = params.replace(K_II_c=params.K_II_d, phi_I_c=params.phi_I_d, phi_II_c=5.0, phi_II_d=5.0,
                       H_I=2.0, H_II_c=2.0, H_II_d=2.0, C01=2 * 0.03 * inertia * w1,
                       T_D1=0.0, T_D2=0.0,
                       T_D3=params.K_I * params.phi_I_d - inertia * rate * RPM)
    out = bridge(v, 2, rate, ripple_rpm=20.0).to_json()
    assert out["sdof"]["theta_m_vehicle"] == pytest.approx(1.0, abs=0.03)
    assert out["sdof"]["zeta"] == pytest.approx(0.03)
    sweep, twodof = out["sdof_sweep"], out["twodof"]
    # 3 %: the 2DOF model is exact since issue 12 (stick-slip of the hysteresis friction,
    # exact preload step); the SDOF sweep regularises both (insensitive to the band: Emax
    # moves < 0.03 % for 10x sharper). Measured 2.7 % on Emax, 1.3 % on the peak.
    assert twodof["Emax_rad"] == pytest.approx(sweep["Emax_rad"], rel=0.03)
    assert twodof["peak_rpm"] == pytest.approx(sweep["peak_rpm"], rel=0.03)


# --- CLI ----------------------------------------------------------------------------------


def test_cli_sdof_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sdof", "--case", "2", "--direction", "up", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {"Emax", "Omega_p", "formula"}
    assert out["formula"]["Emax"] == pytest.approx(emax_formula(SdofParams(eta=1.0), 0.001))
    assert main(["sdof", "--eta", "0.5", "--alpha", "0.02", "--direction", "both", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [o["alpha"] for o in out] == [0.02, -0.02]


@pytest.mark.parametrize("argv", [
    ["sdof", "--case", "3", "--eta", "0.5"], ["sdof", "--case", "99"], ["sdof", "--eta", "2"],
    ["sdof", "--alpha", "0.01", "--omega-start", "1.5", "--omega-end", "1.0"],
    ["sdof", "--rpm-per-s", "100"], ["sdof", "--from-config", "config/truck_4dof.yaml"],
    ["sdof", "--from-config", "config/truck_4dof.yaml", "--rpm-per-s", "100", "--zeta", "0.1"],
    ["sdof", "--from-config", "config/truck_4dof.yaml", "--rpm-per-s", "100", "--plot", "x"],
    ["sdof", "--from-config", "no/such.yaml", "--rpm-per-s", "100"], ["sdof", "--ripple-rpm", "5"],
])
def test_cli_sdof_usage_errors(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("powertrain-sim: error: ")
