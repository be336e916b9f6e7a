"""Parameter loading: the calibrated set loads; every kind of bad file gives one clear error."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from powertrain_sim.params import FIELDS, REQUIRED, ParamError, load_params, params_from_mapping

from .conftest import CONFIG


def _write(tmp_path: Path, data: object) -> Path:
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return path


def _base() -> dict:
    return load_params(CONFIG).to_dict()


def test_default_config_loads_all_paper_keys(params) -> None:
    paper_keys = ("I1 I2 I3 I4 K12 Kg r_hi r_ho r_ui r_uo b C01 C12 C23 C34 K_I K_II_c K_II_d "
                  "K_III phi_I_c phi_I_d phi_II_c phi_II_d Tp H_I H_II_c H_II_d T_D1 T_D2 T_D3")
    assert set(paper_keys.split()) == set(REQUIRED)
    assert set(params.to_dict()) == set(FIELDS)
    assert params.b == pytest.approx(1e-4)  # the paper's 0.1 mm


def test_exponent_floats_are_numbers(tmp_path: Path) -> None:
    """'1.5e4' is a float in YAML 1.2 (PyYAML's plain safe loader would make it a string)."""
    text = re.sub(r"(?m)^K12:.*$", "K12: 1.5e4", CONFIG.read_text())
    assert load_params(_write(tmp_path, text)).K12 == 1.5e4


@pytest.mark.parametrize(
    ("change", "key", "words"),
    [
        ({"I1": -0.01}, "I1", "> 0"),
        ({"Kg": "stiff"}, "Kg", "expected a number"),
        ({"Tp": True}, "Tp", "expected a number"),
        ({"C01": -1.0}, "C01", ">= 0"),
        ({"unknown_thing": 1.0}, "unknown_thing", "unknown key"),
        ({"b": float("inf")}, "b", "finite"),
    ],
)
def test_bad_values_name_the_key(tmp_path: Path, change: dict, key: str, words: str) -> None:
    data = {**_base(), **change}
    with pytest.raises(ParamError) as err:
        load_params(_write(tmp_path, data))
    assert f"'{key}'" in str(err.value) and words in str(err.value)


def test_missing_key(tmp_path: Path) -> None:
    data = _base()
    del data["K_II_d"]
    with pytest.raises(ParamError, match="missing key 'K_II_d'"):
        load_params(_write(tmp_path, data))


@pytest.mark.parametrize("text", ["[1, 2, 3]", "I1: [unclosed", ""])
def test_not_a_mapping_or_not_yaml(tmp_path: Path, text: str) -> None:
    with pytest.raises(ParamError):
        load_params(_write(tmp_path, text))


def test_unreadable_file(tmp_path: Path) -> None:
    with pytest.raises(ParamError, match="cannot read"):
        load_params(tmp_path / "nope.yaml")


def test_frozen_and_replace_validates(params) -> None:
    with pytest.raises(AttributeError):
        params.I1 = 1.0  # type: ignore[misc]
    with pytest.raises(ParamError, match="'K_I'"):
        params.replace(K_I=-1.0)
    with pytest.raises(ParamError, match="unknown key"):
        params.replace(nonsense=1.0)
    assert params_from_mapping(params.to_dict()) == params


@pytest.mark.parametrize("command", ["params", "eig", "simulate"])
def test_cli_bad_config_one_line_nonzero(tmp_path: Path, command: str) -> None:
    data = {**_base(), "I3": -2.0}
    path = _write(tmp_path, data)
    proc = subprocess.run(
        [sys.executable, "-m", "powertrain_sim", command, "--config", str(path), "--json"],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "'I3'" in lines[0] and "Traceback" not in proc.stderr


def test_smoothing_keys_deprecated_and_mesh_damping_choice(tmp_path) -> None:
    """Issue 12: a file that still has the smoothing keys loads, with one warning line per
    key; mesh_damping takes always | contact and nothing else."""
    import warnings

    text = CONFIG.read_text(encoding="utf-8")
    old = tmp_path / "old.yaml"
    old.write_text(text + "eps_theta01: 1.0e-3\neps_dtheta01: 0.05\n", encoding="utf-8")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        p = load_params(old)
    lines = [str(w.message) for w in caught if issubclass(w.category, FutureWarning)]
    assert len(lines) == 2 and all("deprecated" in m for m in lines)
    assert any("eps_theta01" in m for m in lines) and any("eps_dtheta01" in m for m in lines)
    assert p.mesh_damping == "always" and p.as_array()[list(p.to_dict()).index("mesh_damping")] == 0
    contact = tmp_path / "contact.yaml"
    contact.write_text(text.replace("mesh_damping: always", "mesh_damping: contact"), "utf-8")
    assert load_params(contact).mesh_damping == "contact"
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("mesh_damping: always", "mesh_damping: sometimes"), "utf-8")
    with pytest.raises(ParamError, match=r"mesh_damping.*always \| contact"):
        load_params(bad)
