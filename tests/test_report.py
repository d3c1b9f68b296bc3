"""report.html without a browser: the thinning keeps the peaks, a 50 s run at 1 ms stays under 5 MB,
``pptc report`` on a folder from before reports, the one line when a report cannot be written (the
command's own result stands), ``--no-report``, and the status sentences."""

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from pptc.cli import main
from pptc.report.run_report import status_sentence
from pptc.report.thin import peak_indices

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def test_the_thinning_keeps_each_intervals_min_and_max_of_every_series():
    rng = np.random.default_rng(1)
    n, intervals = 50_001, 500
    a = rng.normal(size=n)
    a[12_345] = 40.0                       # a spike of one sample
    b = np.cumsum(rng.normal(size=n))
    b[777] = np.nan
    keep = peak_indices([a, b], n, intervals)
    assert keep[0] == 0 and keep[-1] == n - 1 and np.all(np.diff(keep) > 0)
    assert len(keep) <= 4 * intervals + 2 + 4
    assert 12_345 in keep
    size = -(-n // intervals)
    for start in range(0, n, size):
        part = keep[(keep >= start) & (keep < start + size)]
        for y in (a, b):
            assert np.nanmax(y[part]) == np.nanmax(y[start:start + size])
            assert np.nanmin(y[part]) == np.nanmin(y[start:start + size])
    assert np.array_equal(peak_indices([a[:900]], 900, intervals), np.arange(900))   # short: every row


@pytest.mark.slow
def test_a_50_s_run_at_1_ms_gives_a_report_under_5_mb(built_fmus, tmp_path, capsys):
    out = tmp_path / "ex1"
    assert main(["run", str(SCENARIOS / "example1.toml"), "--out", str(out), "--no-figures"]) == 0
    assert "report" not in capsys.readouterr().out.splitlines()[-1]     # said on a terminal only
    summary = json.loads((out / "summary.json").read_text())
    assert summary["rows"] == 50_001
    text = (out / "report.html").read_text()
    size = (out / "report.html").stat().st_size
    assert 1e6 < size < 5e6, size
    assert 'id="status"' in text and "The run ended ok at t = 50 s" in text
    assert not re.search(r"<script[^>]+src=", text) and "<link" not in text      # nothing loaded from elsewhere
    for heading in ("Output y and reference y_r", "Tracking error e1 in its funnel", "Control input v",
                    "Hysteresis output aleph", "States", "Parameter-estimate norms"):
        assert heading in text, heading
    for key in ("max_bound_ratio", "rms_e1_last_10s", "SHA-256", "PptcControllerN3"):
        assert key in text, key


def test_pptc_report_on_a_folder_from_before_reports(built_fmus, tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["run", str(SCENARIOS / "example2.toml"), "--stop", "1", "--out", str(run), "--quiet",
                 "--no-figures", "--no-report"]) == 0
    assert not (run / "report.html").exists()
    old = tmp_path / "old"                          # no provenance.json: the loops from scenario.toml
    shutil.copytree(run, old)
    (old / "provenance.json").unlink()
    assert main(["report", str(old)]) == 0
    assert capsys.readouterr().out.strip() == f"written: {old / 'report.html'}"
    text = (old / "report.html").read_text()
    assert "Tracking error e1 in its funnel" in text and "No provenance.json in this folder" in text
    (old / "scenario.toml").unlink()                # nor the scenario: every column is plotted
    assert main(["report", str(old), "--quiet"]) == 0
    text = (old / "report.html").read_text()
    assert "controller.e1" in text and "Tracking error e1 in its funnel" not in text
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"pptc report: error: {tmp_path}: not a run, study or tune folder (no summary.json, points.csv " \
                  f"or tune.json)"


def test_a_report_that_cannot_be_written_is_one_line_and_the_run_stands(built_fmus, tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "report.html").mkdir()          # where the report goes, a folder: it cannot be written
    code = main(["run", str(SCENARIOS / "example2.toml"), "--stop", "0.5", "--out", str(out), "--quiet",
                 "--no-figures"])
    assert code == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pptc run: report not written: "), err
    assert json.loads((out / "summary.json").read_text())["status"] == "ok"


@pytest.mark.parametrize("summary, kind, words", [
    ({"status": "ok", "t_end": 50.0, "max_bound_ratio": 0.3354}, "ok", "ended ok at t = 50 s"),
    ({"status": "bound_violated", "t_end": 2.5, "violation_time": 2.5, "max_bound_ratio": 1.0, "message": "m"},
     "bad", "The bound was violated at t = 2.5 s"),
    ({"status": "error", "t_end": 0.3, "failed_instance": "bad", "failed_call": "fmi2DoStep", "message": "x"},
     "bad", "failed at t = 0.3 s in instance 'bad', call fmi2DoStep: x"),
    ({"status": "error", "t_end": 0.0, "failed_instance": "plant", "failed_call": "fmi2ExitInitializationMode",
      "failed_at_initialization": True, "message": "invalid parameter"}, "bad",
     "did not start: instance 'plant', call fmi2ExitInitializationMode refused its initialization"),
    ({"status": "timed_out", "t_end": 7.0, "message": "the time limit"}, "warn", "reached its time limit at t = 7 s"),
])
def test_the_status_sentence_says_what_happened_and_where(summary, kind, words):
    got_kind, sentence = status_sentence(summary)
    assert got_kind == kind and words in sentence, sentence
