"""The compiled kernels' cache folder: modules named by their content, the stale ones pruned."""

from __future__ import annotations

import os

from pptc.batch.kernel import KERNEL_PREFIX, prune_cache


def _module(folder, name: str, age: float) -> None:
    path = folder / f"{name}.py"
    path.write_text("# kernel\n")
    (folder / "__pycache__").mkdir(exist_ok=True)
    cached = folder / "__pycache__" / f"{name}.law-12.py311.nbi"
    cached.write_text("index")
    for suffix in (".0123456789ab.o", ".0123456789ab.json"):       # its native object (pptc.batch.native)
        (folder / f"{name}{suffix}").write_text("object")
    when = 1_700_000_000 - age
    os.utime(path, (when, 1_600_000_000))    # the use time is the access time


def test_the_cache_keeps_the_most_recent_modules_and_drops_old_namings(tmp_path):
    current = [KERNEL_PREFIX + f"{i:020x}" for i in range(5)]
    for age, name in enumerate(current):
        _module(tmp_path, name, age)
    _module(tmp_path, KERNEL_PREFIX + "v3_0123456789abcdef0123", 0.5)     # an older printer's naming
    (tmp_path / "unrelated.py").write_text("kept")

    removed = prune_cache(tmp_path, keep=3)

    assert sorted(removed) == sorted(current[3:] + [KERNEL_PREFIX + "v3_0123456789abcdef0123"])
    left = sorted(p.stem for p in tmp_path.glob(KERNEL_PREFIX + "*.py"))
    assert left == sorted(current[:3])
    assert sorted(p.name.split(".")[0] for p in (tmp_path / "__pycache__").iterdir()) == sorted(current[:3])
    assert sorted(p.name.split(".")[0] for p in tmp_path.glob("*.o")) == sorted(current[:3])
    assert sorted(p.name.split(".")[0] for p in tmp_path.glob("*.json")) == sorted(current[:3])
    assert (tmp_path / "unrelated.py").read_text() == "kept"


def test_pruning_an_empty_or_missing_cache_removes_nothing(tmp_path):
    assert prune_cache(tmp_path) == []
    assert prune_cache(tmp_path / "absent") == []
