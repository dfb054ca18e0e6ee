"""Run storage: one HDF5 file per run, written as it goes, and a SQLite index."""
