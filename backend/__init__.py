"""SMA Lab's backend: controllers, trajectories, headless runs (and, later, the API)."""

__version__ = "0.1.0"
