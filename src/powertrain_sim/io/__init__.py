"""Measurement files in and out: ASAM MDF4 (asammdf) and CSV into input bags, bags out to
Parquet (pyarrow), CSV and MDF4. No rclpy; asammdf and pyarrow are the optional ``io``
extra, imported only when a file of theirs is read or written.

``open_input(path)``: the bag an offline command reads, a measurement file imported into a
temporary bag on the way (``importer``); ``import_measurement``: the same into a bag that
stays; ``export_bag``: the bag's tables into files (``export``).
"""

from .channels import ChannelError
from .export import export_bag
from .importer import ImportOptions, import_measurement, is_measurement, open_input

__all__ = ["ChannelError", "ImportOptions", "export_bag", "import_measurement", "is_measurement",
           "open_input"]
