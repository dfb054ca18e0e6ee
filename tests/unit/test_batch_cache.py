"""The batch kernel's disk cache is stamped with every kernel file (sim.kernel_jit)."""

from __future__ import annotations

import shutil
from pathlib import Path

from smalab.backend import batch_loop, batch_wire
from smalab.backend.control import batch as control_batch
from smalab.sim import batch as sim_batch
from smalab.sim import kernel_jit

ROOT = Path(__file__).resolve().parents[2]


def test_an_edit_to_any_kernel_file_changes_the_stamp(tmp_path: Path) -> None:
    for rel in kernel_jit.KERNEL_FILES:
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(ROOT / rel, tmp_path / rel)
    stamp = kernel_jit.kernel_stamp(tmp_path)
    assert stamp == kernel_jit.kernel_stamp(ROOT)
    seen = {stamp}
    for rel in kernel_jit.KERNEL_FILES:
        path = tmp_path / rel
        original = path.read_bytes()
        path.write_bytes(original + b"\n# an edit\n")
        seen.add(kernel_jit.kernel_stamp(tmp_path))
        path.write_bytes(original)
    assert len(seen) == len(kernel_jit.KERNEL_FILES) + 1
    (tmp_path / kernel_jit.KERNEL_FILES[-1]).unlink()
    assert kernel_jit.kernel_stamp(tmp_path) not in seen


def test_every_kernel_function_is_cached_under_the_kernel_stamp() -> None:
    # numba's own stamp covers only the function's file; the outer loop has the other files'
    # functions compiled into it, so each must carry the stamp of all of them.
    stamp = kernel_jit.kernel_stamp()
    dispatchers = [
        batch_loop.run_group,
        batch_loop._run_member,
        batch_wire.wire_period,
        control_batch.model_decide,
        control_batch.paper_decide,
        sim_batch.encoder_counts,
    ]
    for d in dispatchers:
        assert d._cache._impl.locator.get_source_stamp() == stamp, d


def test_the_kernel_files_are_the_files_that_use_kernel_jit() -> None:
    users = {
        str(p.relative_to(ROOT))
        for folder in ("sim", "backend")
        for p in (ROOT / folder).rglob("*.py")
        if "kernel_jit(" in p.read_text() or p.name == "batch_slots.py"
    }
    assert users == set(kernel_jit.KERNEL_FILES)
