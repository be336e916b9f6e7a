"""The files the package ships (package data under ``powertrain_sim/data/``), found through
``importlib.resources`` so that they are there in an installed copy, not only in a checkout.

- ``data/config/``: truck_4dof.yaml (vehicle), table1_targets.yaml (Table 1),
  driveline_estimator.yaml (node parameters);
- ``data/bags/``: startup_demo/, shutdown_demo/ (synthetic flywheel bags); truth_a/,
  truth_b/, truth_c/ (truth bags, ``synth vehicle``: measured flywheel and hub speeds and
  the true states, each with the truth's parameters in ``truth.yaml``).

The checkout's top-level ``config`` and ``bags/startup_demo``, ``bags/shutdown_demo`` are
symbolic links to these folders (one copy of the bytes). The functions return file-system
paths: the bag reader and the YAML loaders open paths, and pip installs packages as files.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

BUNDLED_BAGS = ("startup_demo", "shutdown_demo", "truth_a", "truth_b", "truth_c")
TRUTH_BAGS = ("truth_a", "truth_b", "truth_c")


def data_dir() -> Path:
    """The package's data folder (``.../powertrain_sim/data``)."""
    root = files("powertrain_sim") / "data"
    if not isinstance(root, Path):  # a zip import: nothing here reads from one
        raise RuntimeError(f"powertrain_sim's data is not on the file system ({root!r})")
    return root


def config_path(name: str) -> Path:
    """A bundled config file, e.g. ``config_path("truck_4dof.yaml")``."""
    return data_dir() / "config" / name


def bundled_bag(name: str) -> Path:
    """A bundled bag folder, e.g. ``bundled_bag("startup_demo")``."""
    if name not in BUNDLED_BAGS:
        raise ValueError(f"bundled bag {name!r}: the package ships {', '.join(BUNDLED_BAGS)}")
    return data_dir() / "bags" / name
