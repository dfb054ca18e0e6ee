"""One run, one HDF5 file, written as it goes: the run file package.

    writer.py   RunWriter: the SWMR file while the run goes (free space, reserve, faults)
    journal.py  the tail journal beside it: the rows and events since the last flush
    reader.py   open_for_read, read, read_attrs, read_events (CorruptRunFile for a bad file)
    plain.py    finished files: write_plain (a whole copy), set_attrs, write_derived
    repair.py   repair: a killed writer's file and journal as one finished file
    superblock.py  a killed plain writer's "open for write" flags, cleared on a copy (h5clear -s)
    layout.py   the datasets, types, units, NeXus groups and shared helpers

The rest of SMA Lab uses this package's names (`runfile.RunWriter`, `runfile.read`, ...).

Layout (docs/data.md has it in full): per-tick datasets (chunked, growing) `tick`,
`t_s` (run time), `wall_s` (the wall clock of each tick), `t_traj_s`, `T_meas_C`,
`T_true_C`, `T_ref_C`, `width_ms`, `switch`, `encoder_counts` ((n, wires) where per
wire), `wire` (the wire numbers); `events` (JSON, variable-length UTF-8 strings);
every dataset with a `units` attribute. NeXus groups `/entry` (NXentry) and
`/entry/data` (NXdata: signal T_meas_C, axes t_s and wire; hard links to the same
datasets, nothing copied), so h5web and silx plot a run as it is. Written when the run
finishes (not on the pump's path): the derived columns `strain_model`,
`strain_measured`, `stress_MPa`, `stress_sd_MPa`, and `/entry/end_time`. Attributes
`run_id`, `uuid`, `start_time` (ISO-8601 with zone), `versions`, `metadata`, `version`,
`state`, `config`, `gains`, `trajectory`, `controller`, `seed`, `created`, `tick0`, `tick_s`, later
`start_s`, `reason`, `metrics`. The file format is bounded to HDF5 1.10's (`LIBVER`),
so HDF5 1.10 and later read it. Older files (no wall_s, units, NeXus groups or derived
columns; events as fixed `S4096`) read the same way.
"""

from smalab.backend.storage.runfile.journal import journal_path
from smalab.backend.storage.runfile.layout import (
    DERIVED,
    DESCRIPTIONS,
    DTYPES,
    EVENT_DTYPE,
    JOINT_DERIVED,
    LAYOUT,
    LIBVER,
    PER_JOINT,
    PER_TICK,
    PER_WIRE,
    attr_lock,
    storage_error,
)
from smalab.backend.storage.runfile.plain import set_attrs, write_derived, write_plain
from smalab.backend.storage.runfile.reader import open_for_read, read, read_attrs, read_events
from smalab.backend.storage.runfile.repair import LOST_KIND, repair
from smalab.backend.storage.runfile.writer import RunWriter

__all__ = [
    "DERIVED",
    "DESCRIPTIONS",
    "DTYPES",
    "EVENT_DTYPE",
    "JOINT_DERIVED",
    "LAYOUT",
    "LIBVER",
    "LOST_KIND",
    "PER_JOINT",
    "PER_TICK",
    "PER_WIRE",
    "RunWriter",
    "attr_lock",
    "journal_path",
    "open_for_read",
    "read",
    "read_attrs",
    "read_events",
    "repair",
    "set_attrs",
    "storage_error",
    "write_derived",
    "write_plain",
]
