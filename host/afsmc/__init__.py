"""AFSMC thruster-board test bench: plant simulator, float reference, SIL runner."""

__version__ = "0.1.0"
