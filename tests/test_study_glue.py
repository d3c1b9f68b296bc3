"""What a batch study's command does around its loop (docs/performance.md, "The batch engine"): the
console script's collector settings for the study commands, the FMUs' up-to-date check through its
cache of source hashes, and the overlap of the workers' start with the parent's glue."""

import gc
import subprocess
import sys

_COLLECTOR = r"""
import gc, json, sys
from pptc.cli.process import study_collector
before = gc.get_threshold()
said = study_collector(sys.argv[1:])
print(json.dumps([before, gc.get_threshold(), gc.get_freeze_count() > 0, said]))
"""


def _collector(*argv):
    import json

    done = subprocess.run([sys.executable, "-c", _COLLECTOR, *argv], capture_output=True, text=True, check=True)
    return json.loads(done.stdout)


def test_study_commands_freeze_the_imports_and_collect_rarely():
    from pptc.cli.process import STUDY_GC_THRESHOLD

    for argv in (("sweep", "s.toml", "--workers", "2"), ("--quiet", "tune", "t.toml")):
        before, after, frozen, said = _collector(*argv)
        assert said and frozen and tuple(after) == STUDY_GC_THRESHOLD
        assert after[0] > before[0]


def test_other_commands_and_the_library_keep_the_collector_as_it_is():
    for argv in (("run", "scenario.toml"), (), ("--version",)):
        before, after, frozen, said = _collector(*argv)
        assert not said and not frozen and after == before


def test_main_in_process_leaves_the_collector_alone(tmp_path):
    from pptc.cli.app import main

    before = gc.get_threshold()
    assert main(["sweep", str(tmp_path / "no-such-study.toml")]) != 0
    assert gc.get_threshold() == before


def _old(folder, seconds=60):
    import os
    import time

    past = time.time() - seconds
    for path in [folder, *folder.rglob("*")]:
        os.utime(path, (past, past), follow_symlinks=False)


def _sources(tmp_path, monkeypatch):
    """The plant and fmus sources copied (their times a minute old), the builder pointed at them, the
    cache of source hashes in a folder of the test's, and a count of the hashes computed."""
    import shutil

    from pptc.fmubuild import builder
    from pptc.fmubuild.fmudir import source_folder

    for name in ("plant", "fmus"):
        shutil.copytree(source_folder(name), tmp_path / "src" / name, ignore=shutil.ignore_patterns("__pycache__"))
    _old(tmp_path / "src")
    monkeypatch.setattr(builder, "source_folder", lambda package: tmp_path / "src" / package)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    computed = []
    real = builder.source_hash
    monkeypatch.setattr(builder, "source_hash", lambda *a: computed.append(1) or real(*a))
    return builder, real, computed


def test_the_up_to_date_check_reuses_a_hash_while_no_source_changes(tmp_path, monkeypatch):
    from pptc.fmubuild import builtin_variant

    builder, real, computed = _sources(tmp_path, monkeypatch)
    variant = builtin_variant("PptcPlantExample2")
    first = builder.checked_source_hash(variant)
    assert first == real(variant) and len(computed) == 1 and builder.hash_cache_file().is_file()
    assert builder.checked_source_hash(variant) == first and len(computed) == 1          # from the cache
    assert builder.checked_source_hash(variant, 3) == real(variant, 3) != first          # its own entry
    (tmp_path / "src" / "plant" / "notes.txt").write_text("not a module")               # the folder changed
    assert builder.checked_source_hash(variant) == first and len(computed) == 3


def test_a_changed_source_changes_the_hash_through_the_cache(tmp_path, monkeypatch):
    from pptc.fmubuild import builtin_variant

    builder, real, computed = _sources(tmp_path, monkeypatch)
    variant = builtin_variant("PptcPlantExample2")
    first = builder.checked_source_hash(variant)
    shipped = [path for name, path in builder.hashed_files(variant) if name.startswith("plant/")]
    assert shipped
    text = shipped[-1].read_text()
    shipped[-1].write_text(text.replace("\n", "\n# edited\n", 1))      # same folder entries, new content
    second = builder.checked_source_hash(variant)
    assert second == real(variant) != first
    assert builder.checked_source_hash(variant) == second and len(computed) == 3      # fresh: not cached
    shipped[-1].write_text(text)                                                   # back, the size the same
    assert builder.checked_source_hash(variant) == first


def test_a_cache_that_is_no_cache_is_no_error(tmp_path, monkeypatch):
    from pptc.fmubuild import builtin_variant

    builder, real, computed = _sources(tmp_path, monkeypatch)
    variant = builtin_variant("PptcPlantExample2")
    builder.hash_cache_file().parent.mkdir(parents=True)
    builder.hash_cache_file().write_text("[1, 2")
    assert builder.checked_source_hash(variant) == real(variant)
    assert builder.checked_source_hash(variant) == real(variant) and len(computed) == 1      # written anew
