"""Hostile corpus, input side: generated scenario, study, option and archive cases.

Each case asserts its outcome class: exit code 2, exactly one line on stderr, no traceback,
no folder made on refusal and nothing written outside the working folder. Cases that are
accepted (a BOM, names that are mapped) assert a clean run instead.
"""

import os
import shutil
import struct
import zipfile
from pathlib import Path

import pytest

from pptc.cli import main
from pptc.errors import UnsafeFmuError
from pptc.master.archive import check_fmu_archive
from waiting import wait_for

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"

BASE = """{head}
[experiment]
start = {start}
stop = {stop}
step = {step}

[instances.{inst}]
fmu = "PptcPlantExample1"
parameters = {{ iota = {param} }}

[output]
decimation = {dec}
"""

DEFAULTS = dict(head='name = "hostile"', start="0.0", stop="1.0", step="0.01", inst="plant", param="3.0", dec="1")


def scenario_text(**changes):
    return BASE.format(**{**DEFAULTS, **changes})


def _tree(root: Path):
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def refused(capsys, tmp_path, monkeypatch, argv, *words):
    """Run ``pptc argv`` in tmp_path/work: exit 2, one stderr line, nothing made in the folder."""
    work = tmp_path / "work"
    work.mkdir(exist_ok=True)
    monkeypatch.chdir(work)
    before = _tree(tmp_path)
    capsys.readouterr()
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2, (argv, out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err and "Error:" not in lines[0].split("error:", 1)[0]
    for word in words:
        assert word in err, (word, err)
    assert _tree(tmp_path) == before, "a refusal wrote files"
    return lines[0]


# -- output location: names that are not plain file names ------------------------------------------
BAD_NAMES = ["/tmp/abs", "../up", "..", ".", "a/b", "a\\\\b", ".hidden", "-dash", "a b", "a\\nb", "a\\tb", "a,b",
             'a\\"b', "a'b", "a:b", "a*b", "a?b", "a|b", "a<b", "x" * 101, "caf\u00e9", "a\\u0000b", "a;b", "$HOME"]


@pytest.mark.parametrize("name", BAD_NAMES)
def test_scenario_name_is_a_plain_file_name(tmp_path, capsys, monkeypatch, name):
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(head=f'name = "{name}"'), encoding="utf-8")
    refused(capsys, tmp_path, monkeypatch, ["run", str(path), "--no-figures"], "name")


@pytest.mark.parametrize("name", BAD_NAMES[:12])
def test_study_name_is_a_plain_file_name(tmp_path, capsys, monkeypatch, name):
    (tmp_path / "base.toml").write_text(scenario_text())
    study = tmp_path / "st.toml"
    study.write_text(f'name = "{name}"\nscenario = "base.toml"\n[[sweep]]\n[[sweep.axis]]\n'
                     f'parameter = "plant.iota"\nvalues = [3.0]\n')
    refused(capsys, tmp_path, monkeypatch, ["sweep", str(study), "--no-figures"], "name")


@pytest.mark.parametrize("stem", ["my study", "a,b", "x'y"])
def test_a_file_name_that_is_not_plain_is_mapped(tmp_path, stem):
    from pptc.fmubuild import VARIANTS
    from pptc.config.scenario import load_scenario

    path = tmp_path / f"{stem}.toml"
    path.write_text(scenario_text(head=""))
    name = load_scenario(path, [v.name for v in VARIANTS]).name
    assert "/" not in name and " " not in name and "," not in name and "'" not in name


# -- numbers at the edges -------------------------------------------------------------------------
HUGE = "1" + "0" * 400
NUMBER_CASES = [
    ("start", {"start": HUGE}), ("start", {"start": "-" + HUGE}), ("stop", {"stop": HUGE}),
    ("step", {"step": HUGE}), ("stop", {"stop": "inf"}), ("stop", {"stop": "nan"}), ("start", {"start": "-inf"}),
    ("step", {"step": "nan"}), ("step", {"step": "0.0"}), ("step", {"step": "-1e-3"}), ("step", {"step": "1e-300"}),
    ("stop", {"start": "-1e308", "stop": "1e308"}), ("step", {"stop": "1e-8", "step": "1e-24"}),
    ("decimation", {"dec": HUGE}), ("decimation", {"dec": "0"}), ("decimation", {"dec": "-3"}),
    ("decimation", {"dec": "1.5"}), ("decimation", {"dec": "true"}), ("iota", {"param": HUGE}),
    ("iota", {"param": "nan"}), ("iota", {"param": "inf"}), ("stop", {"stop": "1e400"}),
]


@pytest.mark.parametrize("key, changes", NUMBER_CASES, ids=[f"{k}-{i}" for i, (k, _) in enumerate(NUMBER_CASES)])
def test_numbers_at_the_edges_are_refused_with_their_key(tmp_path, capsys, monkeypatch, key, changes):
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(**changes))
    refused(capsys, tmp_path, monkeypatch, ["run", str(path), "--no-figures"], key)


OPTION_CASES = [["--stop", "inf"], ["--stop", "nan"], ["--step", "inf"], ["--step", "1e-300"], ["--stop", "1e308"],
                ["--decimation", "0"], ["--decimation", "-1"], ["--time-limit", "0"], ["--time-limit", "inf"],
                ["--time-limit", "nan"], ["--set", "plant.iota=inf"], ["--set", "plant.iota=nan"],
                ["--set", "nope.iota=1"], ["--set", "=1"], ["--set", "plant.iota=abc"]]


@pytest.mark.parametrize("option", OPTION_CASES, ids=["_".join(o) for o in OPTION_CASES])
def test_options_at_the_edges_are_refused(tmp_path, capsys, monkeypatch, option):
    path = tmp_path / "s.toml"
    path.write_text(scenario_text())
    line = refused(capsys, tmp_path, monkeypatch, ["run", str(path), "--no-figures", *option])
    assert option[0] in line or "command line" in line or "--set" in line


@pytest.mark.parametrize("depth", [100, 2000, 100_000])
@pytest.mark.parametrize("kind", ["array", "table"])
def test_deep_nesting_is_one_line(tmp_path, capsys, monkeypatch, depth, kind):
    path = tmp_path / "s.toml"
    nested = "[" * depth + "]" * depth if kind == "array" else "{a = " * depth + "1" + "}" * depth
    path.write_text(scenario_text() + f"\n[extra]\nx = {nested}\n")
    refused(capsys, tmp_path, monkeypatch, ["run", str(path)], str(path))


# -- files that are not files ---------------------------------------------------------------------
def _make(kind, path: Path):
    if kind == "directory":
        path.mkdir()
    elif kind == "fifo":
        os.mkfifo(path)
    elif kind == "devzero":
        path.symlink_to("/dev/zero")
    elif kind == "binary":
        path.write_bytes(bytes(range(256)) * 64)
    elif kind == "huge":
        path.write_bytes(b"# " + b"x" * (5 << 20) + b"\n")
    elif kind == "nul":
        path.write_text(scenario_text() + "\0\n")
    elif kind == "latin1":
        path.write_bytes(scenario_text().replace("hostile", "h\u00e9").encode("latin-1"))
    elif kind == "missing":
        pass
    elif kind == "dangling":
        path.symlink_to(path.parent / "nowhere")
    elif kind == "empty":
        path.write_text("")


FILE_KINDS = ["directory", "fifo", "devzero", "binary", "huge", "nul", "latin1", "missing", "dangling", "empty"]


@pytest.mark.parametrize("kind", FILE_KINDS)
@pytest.mark.parametrize("command", ["run", "sweep", "export-ssp"])
def test_files_that_are_not_scenario_files(tmp_path, capsys, monkeypatch, kind, command):
    path = tmp_path / "input.toml"
    _make(kind, path)
    argv = [command, str(path)] + (["-o", str(tmp_path / "x.ssp")] if command == "export-ssp" else [])
    refused(capsys, tmp_path, monkeypatch, argv, str(path))


@pytest.mark.parametrize("kind", ["directory", "fifo", "missing"])
def test_an_fmu_path_that_is_not_a_file(tmp_path, capsys, monkeypatch, kind):
    fmu = tmp_path / "thing.fmu"
    _make(kind, fmu)
    path = tmp_path / "s.toml"
    path.write_text(scenario_text().replace('"PptcPlantExample1"', f'"{fmu}"'))
    word = {"directory": "is a directory", "fifo": "not a regular file", "missing": "does not exist"}[kind]
    refused(capsys, tmp_path, monkeypatch, ["run", str(path)], word)


def test_a_utf8_bom_is_accepted(tmp_path):
    from pptc.fmubuild import VARIANTS
    from pptc.config.scenario import load_scenario

    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + scenario_text().encode())
    assert load_scenario(path, [v.name for v in VARIANTS]).name == "hostile"


# -- names that break the CSV -----------------------------------------------------------------------
BAD_INSTANCES = ['"a,b"', '"a\\"b"', '"a\\nb"', '"a\\rb"', '"a b"', '"a;b"', '"1abc"', '"a\\tb"', "\"a'b\"",
                 '"a=b"', '"a/b"', '""', '"a\\u0000b"']


@pytest.mark.parametrize("inst", BAD_INSTANCES)
def test_instance_names_that_would_break_the_csv_are_refused(tmp_path, capsys, monkeypatch, inst):
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(inst=inst))
    refused(capsys, tmp_path, monkeypatch, ["run", str(path)], "instances.")


def test_variable_names_with_commas_quotes_and_newlines_are_quoted(tmp_path):
    import csv

    from pptc.results.writer import ResultsWriter

    names = ["p.x[1,2]", 'p."q"', "p.a\nb", "p.plain"]
    w = ResultsWriter(tmp_path, names)
    w.add((0.0, 1.0, 2.0, 3.0, float("nan")))
    w.flush()
    w.close()
    with open(tmp_path / "results.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["time"] + names and len(rows) == 2 and rows[1][-1] == "nan"


# -- studies ----------------------------------------------------------------------------------------
STUDY_CASES = [
    ('[[sweep]]\nname = "a/b"\n[[sweep.axis]]\nparameter = "plant.iota"\nvalues = [1.0]\n', "sweep[0].name"),
    ('[[sweep]]\nname = ".."\n[[sweep.axis]]\nparameter = "plant.iota"\nvalues = [1.0]\n', "sweep[0].name"),
    ('[[montecarlo]]\nsamples = 2\nseed = -1\n[[montecarlo.axis]]\nparameter = "plant.iota"\nlow = 1\nhigh = 2\n',
     "montecarlo[0].seed"),
    ('[[montecarlo]]\nsamples = 2\nseed = ' + HUGE + '\n[[montecarlo.axis]]\nparameter = "plant.iota"\nlow = 1\n'
     'high = 2\n', "montecarlo[0].seed"),
    ('[[montecarlo]]\nsamples = 100000000\n[[montecarlo.axis]]\nparameter = "plant.iota"\nlow = 1\nhigh = 2\n',
     "montecarlo[0].samples"),
    ('[[sweep]]\n[[sweep.axis]]\nparameter = "plant.iota"\nfrom = 1\nto = 2\nnum = 1000\n[[sweep.axis]]\n'
     'parameter = "plant.hbar"\nfrom = 1\nto = 2\nnum = 1000\n', "points"),
    ('[[sweep]]\n[[sweep.axis]]\nparameter = "plant.iota"\nfrom = 1\nto = 2\nnum = ' + HUGE + '\n', "num"),
    ('[[sweep]]\n[[sweep.axis]]\nparameter = "plant.iota"\nvalues = [' + HUGE + ']\n', "values[0]"),
    ('[find_max_step]\nlow = "small"\n', "find_max_step.low"),
    ('[find_max_step]\nlow = true\n', "find_max_step.low"),
    ('[find_max_step]\nratio = [1.2]\n', "find_max_step.ratio"),
    ('find_max_step = 3\n', "find_max_step"),
    ('[find_max_step]\nhigh = ' + HUGE + '\n', "find_max_step.high"),
    ('[run]\ndecimation = 0\n', "run.decimation"),
    ('[run]\ntime_limit = -1\n', "run.time_limit"),
    ('[run]\ntime_limit = "1 s"\n', "run.time_limit"),
    ('[run]\nstop = inf\n', "stop"),
    ('[run]\nkeep_results = 1\n', "run.keep_results"),
    ('description = 3\n', "description"),
]


@pytest.mark.parametrize("text, key", STUDY_CASES, ids=[f"study{i}" for i in range(len(STUDY_CASES))])
def test_study_mistakes_are_one_line_with_their_key(tmp_path, capsys, monkeypatch, text, key):
    (tmp_path / "base.toml").write_text(scenario_text())
    study = tmp_path / "st.toml"
    study.write_text(('scenario = "base.toml"\n' + text) if not text.startswith(("description", "find_max_step ="))
                     else (text + 'scenario = "base.toml"\n'))
    refused(capsys, tmp_path, monkeypatch, ["sweep", str(study), "--no-figures"], key)


def test_an_unreachable_scheduler_is_one_line(tmp_path, capsys, monkeypatch):
    pytest.importorskip("dask.distributed")
    (tmp_path / "base.toml").write_text(scenario_text())
    study = tmp_path / "st.toml"
    study.write_text('scenario = "base.toml"\n[[sweep]]\n[[sweep.axis]]\nparameter = "plant.iota"\nvalues = [3.0]\n')
    monkeypatch.chdir(tmp_path)
    capsys.readouterr()
    code = main(["sweep", str(study), "--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path / "o"),
                 "--no-figures"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "scheduler" in err and "Traceback" not in err


# -- environment ------------------------------------------------------------------------------------
@pytest.mark.parametrize("command", ["export-ssp", "export-container"])
def test_export_to_a_directory_is_refused(tmp_path, capsys, monkeypatch, built_fmus, command):
    target = tmp_path / ("d.ssp" if command == "export-ssp" else "d.fmu")
    target.mkdir()
    refused(capsys, tmp_path, monkeypatch, [command, str(SCENARIOS / "example1.toml"), "-o", str(target)],
            "is a directory")


def test_build_into_a_file_or_unwritable_folder_is_one_line(tmp_path, capsys, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("")
    refused(capsys, tmp_path, monkeypatch, ["build", "--out", str(blocker), "--only", "PptcReference"], "file")


# -- malformed FMU archives -------------------------------------------------------------------------
def _entry_offsets(path):
    with zipfile.ZipFile(path) as z:
        return {i.filename: i for i in z.infolist()}


def _corrupt(src: Path, dst: Path, how: str):
    data = bytearray(src.read_bytes())
    infos = _entry_offsets(src)
    md = infos["modelDescription.xml"]
    binary = next(i for n, i in infos.items() if n.startswith("binaries/linux64/") and n.endswith(".so"))
    if how in ("crc", "encrypted", "method", "size"):
        target = md if how != "crc" else binary
        # central directory record of the target
        pos = 0
        while True:
            pos = data.find(b"PK\x01\x02", pos)
            name_len = struct.unpack_from("<H", data, pos + 28)[0]
            if data[pos + 46:pos + 46 + name_len].decode() == target.filename:
                break
            pos += 4
        local = target.header_offset
        if how == "crc":
            name_len, extra_len = struct.unpack_from("<HH", data, local + 26)
            start = local + 30 + name_len + extra_len
            data[start + target.compress_size // 2] ^= 0xFF
        elif how == "encrypted":
            for base in (pos + 8, local + 6):
                struct.pack_into("<H", data, base, struct.unpack_from("<H", data, base)[0] | 1)
        elif how == "method":
            struct.pack_into("<H", data, pos + 10, 99)
            struct.pack_into("<H", data, local + 8, 99)
        elif how == "size":
            struct.pack_into("<I", data, pos + 24, target.file_size + 1000)
            struct.pack_into("<I", data, local + 22, target.file_size + 1000)
        dst.write_bytes(bytes(data))
        return
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            content = zin.read(info)
            if info.filename == binary.filename:
                content = b"" if how == "empty-binary" else b"this is no shared library" * 10
            zout.writestr(info.filename, content)


ARCHIVE_CASES = ["crc", "encrypted", "method", "size", "empty-binary", "text-binary"]


@pytest.mark.parametrize("how", ARCHIVE_CASES)
def test_malformed_archives_are_refused_in_one_line(tmp_path, third_party_fmus, how):
    bad = tmp_path / f"bad-{how}.fmu"
    _corrupt(third_party_fmus["source"], bad, how)
    with pytest.raises(UnsafeFmuError) as info:
        check_fmu_archive(bad)
    assert "\n" not in str(info.value) and str(bad) in str(info.value)


@pytest.mark.parametrize("how", ARCHIVE_CASES)
def test_malformed_archives_in_a_run_leave_nothing(tmp_path, capsys, monkeypatch, third_party_fmus, how):
    """Refused before anything is extracted: the extraction cache gains nothing, not even half a folder."""
    from pptc.master.extraction import cache_root

    bad = tmp_path / f"bad-{how}.fmu"
    _corrupt(third_party_fmus["source"], bad, how)
    path = tmp_path / "s.toml"
    path.write_text(f'[experiment]\nstop = 0.1\nstep = 0.01\n[instances.src]\nfmu = "{bad}"\n')
    before = set(cache_root().iterdir()) if cache_root().is_dir() else set()
    refused(capsys, tmp_path, monkeypatch, ["run", str(path), "--no-figures"], str(bad))
    assert (set(cache_root().iterdir()) if cache_root().is_dir() else set()) == before


def test_the_good_archive_passes(third_party_fmus):
    assert check_fmu_archive(third_party_fmus["source"]).coSimulation is not None


# -- messages ---------------------------------------------------------------------------------------
def test_a_wrong_analysis_signal_is_named_by_its_key(tmp_path, capsys, monkeypatch, built_fmus):
    text = (SCENARIOS / "example1.toml").read_text().replace('e1 = "controller.e1"', 'e1 = "controller.e1x"')
    assert "controller.e1x" in text
    path = tmp_path / "s.toml"
    path.write_text(text)
    line = refused(capsys, tmp_path, monkeypatch, ["run", str(path), "--no-figures"], "analysis[0].e1")
    assert "output.record" not in line


# -- plant description files: hostile expressions and files through pptc build --plant ----------------
HOSTILE_PLANTS = [
    ('f = ["__import__(\'os\').system(\'touch pwned\')", "0"]', "not of attribute access"),
    ('f = ["__import__(\'os\')", "0"]', "unknown function '__import__'"),
    ('f = ["().__class__.__bases__[0]", "0"]', "subscripts"),
    ('f = ["open(\'/etc/passwd\')", "0"]', "unknown function 'open'"),
    ('f = ["(lambda: 0)()", "0"]', "only calls of the named functions"),
    ('f = ["[x1 for x1 in (1,)]", "0"]', "comprehensions"),
    ('f = ["x1 if x1 else 0", "0"]', "conditional expressions"),
    ('f = ["exec(\'1\')", "0"]', "unknown function 'exec'"),
    ('f = ["sin.__globals__", "0"]', "attribute access"),
    ('f = ["' + "-" * 9000 + 'x1", "0"]', "nested too deeply"),
    ('f = ["' + "x1 + " * 3000 + 'x1", "0"]', "characters long"),
    ('f = ["1e999*x1", "0"]', "not finite"),
    ('f = ["' + "9" * 400 + '*x1", "0"]', "number"),
    ('f = ["x2", "0"]', "strict-feedback"),
    ('f = ["0", "0"]\n[parameters]\nx1 = 1.0', "reserved"),
    ('f = ["0", "0"]\n[parameters]\n__class__ = 1.0', "letter"),
    ('name = "../../escape"\nf = ["0", "0"]', "identifier"),
    ('name = "/abs"\nf = ["0", "0"]', "identifier"),
    ('name = "PptcControllerN3"\nf = ["0", "0", "0"]', "built-in FMU"),
    ('f = "x1"', "non-empty array"),
    ('f = [' + ", ".join(['"0"'] * 40) + ']', "at most 32"),
]


@pytest.mark.parametrize("text, word", HOSTILE_PLANTS, ids=[f"plant{i}" for i in range(len(HOSTILE_PLANTS))])
def test_hostile_plant_descriptions_are_refused(tmp_path, capsys, monkeypatch, text, word):
    path = tmp_path / "plant.toml"
    path.write_text(text + "\n", encoding="utf-8")
    out = tmp_path / "built"
    refused(capsys, tmp_path, monkeypatch, ["build", "--plant", str(path), "--out", str(out)], word)
    assert not (tmp_path / "work" / "pwned").exists()


def test_a_file_damaged_after_its_check_is_checked_again(tmp_path, third_party_fmus):
    """The read-through of every entry is skipped only for a file already checked and unchanged."""
    good, bad = tmp_path / "good.fmu", tmp_path / "bad.fmu"
    good.write_bytes(third_party_fmus["source"].read_bytes())
    check_fmu_archive(good)
    check_fmu_archive(good)                     # checked once in this process: passes again
    _corrupt(third_party_fmus["source"], bad, "crc")
    checked = good.stat().st_mtime_ns

    def clock_moved():                          # a file written now gets a later time than the checked one
        (tmp_path / "clock").write_bytes(b"")
        return (tmp_path / "clock").stat().st_mtime_ns > checked
    wait_for(clock_moved, "the file system's clock to move past the checked file's time", every=0.001)
    good.write_bytes(bad.read_bytes())          # the same path, the same size, damaged in place
    with pytest.raises(UnsafeFmuError, match="damaged|CRC|Bad"):
        check_fmu_archive(good)
