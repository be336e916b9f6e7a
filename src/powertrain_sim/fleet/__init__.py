"""Fleet runs: many bags through ``analyze`` on a Dask cluster, one table and one page.

Orchestration only: the per-bag work (``work.process_bag``) calls ``report.analyze`` and
``report.write`` as ``analyze`` does; ``run.run_fleet`` hands bags to Dask (a local
cluster of processes, or a running one) and gathers the rows; ``table`` writes
fleet.parquet and fleet.csv, ``page`` fleet.html. docs/fleet.md.
"""

from .inputs import FleetInputError, expand_inputs
from .run import FleetOptions, FleetSummary, run_fleet

__all__ = ["FleetInputError", "FleetOptions", "FleetSummary", "expand_inputs", "run_fleet"]
