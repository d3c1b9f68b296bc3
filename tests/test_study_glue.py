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
