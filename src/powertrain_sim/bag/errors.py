"""The bag package's errors: one line each, saying what and where (the CLI prints them)."""

from __future__ import annotations

from pathlib import Path


class BagError(Exception):
    """A bag that cannot be created, read or repaired; the message says why."""


class UnfinalisedBagError(BagError):
    """An MCAP without its summary and footer, as a killed recorder leaves it: readable
    again after ``powertrain-sim bag recover BAG``."""

    def __init__(self, bag: str | Path, mcap: str | Path) -> None:
        self.bag, self.mcap = Path(bag), Path(mcap)
        super().__init__(f"{self.bag}: {self.mcap.name} was not finalised (its recorder was "
                         f"killed?); run `powertrain-sim bag recover {self.bag}`")


class SchemaError(BagError, LookupError):
    """A message type whose definition is not installed (no .msg / type description)."""
