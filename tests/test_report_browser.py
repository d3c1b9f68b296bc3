"""report.html in a real browser (headless Chromium): each kind of report opens with no console
error and no request leaving the file, every plot and figure drawn (its area in a screenshot is not
blank), the status sentence and the table present. Reports of a run that kept its funnel, one that
violated the bound and one that failed in an FMU; a study, a max-step scan and a tune.

Chromium is Debian's ``chromium`` package (``.ci/run`` installs it where it is missing); without it
these tests skip, except in CI (``CI=true``), where they fail.
"""

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from pptc.cli import main

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
WIDTH = 1280

PROBE = """<script>
window.__pptcErrors = [];
(function(){ var original = console.error;
 console.error = function(){ window.__pptcErrors.push(Array.prototype.join.call(arguments, ' ')); original.apply(console, arguments); };
 window.addEventListener('error', function(e){ window.__pptcErrors.push('uncaught: ' + e.message); });
 window.addEventListener('unhandledrejection', function(e){ window.__pptcErrors.push('rejected: ' + e.reason); });
})();
function __pptcCanvases(root){ var n = root.querySelectorAll('canvas').length;
 root.querySelectorAll('*').forEach(function(el){ if (el.shadowRoot) n += __pptcCanvases(el.shadowRoot); }); return n; }
window.addEventListener('load', function(){ setTimeout(function(){
 var box = function(el){ var r = el.getBoundingClientRect(); return [r.left + scrollX, r.top + scrollY, r.width, r.height]; };
 var out = {errors: window.__pptcErrors, height: document.documentElement.scrollHeight,
   plots: Array.prototype.map.call(document.querySelectorAll('div.plot'), function(el){ return {box: box(el), canvases: __pptcCanvases(el)}; }),
   images: Array.prototype.map.call(document.querySelectorAll('img.figure'), function(el){ return {box: box(el), loaded: el.complete && el.naturalWidth > 0}; }),
   status: (document.getElementById('status') || {}).textContent || null,
   requests: performance.getEntriesByType('resource').map(function(e){ return e.name; })
     .filter(function(u){ return !/^(file|data|blob):/.test(u); }),
   tables: document.querySelectorAll('table').length,
   sortable: Array.prototype.map.call(document.querySelectorAll('table.sortable'), function(t){ return t.tBodies[0].rows.length; })};
 var pre = document.createElement('pre'); pre.id = 'pptc-probe'; pre.textContent = JSON.stringify(out); document.body.appendChild(pre);
}, 1500); });
</script>"""
"""Put first into a copy of the report: records console errors and uncaught exceptions, then where
each plot and figure is, how many canvases each plot has, the status sentence and the tables."""

OFFLINE = ["--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           "--disable-default-apps", "--enable-logging=stderr", "--v=1", "--virtual-time-budget=8000",
           "--host-resolver-rules=MAP * ~NOTFOUND", "--proxy-server=http://127.0.0.1:9", "--proxy-bypass-list=<-loopback>"]
"""Headless, and nothing can leave the machine: no name resolves, every request goes to a closed local
port (Chromium's own background requests included; the page's are caught by the probe)."""


@pytest.fixture(scope="module")
def chromium():
    found = shutil.which("chromium") or shutil.which("chromium-browser")
    if found is None:
        if os.environ.get("CI") == "true":
            pytest.fail("chromium is not installed (.ci/run installs it with apt-get where it is missing)")
        pytest.skip("chromium is not installed (apt-get install chromium)")
    return found


def _browse(chromium, page: Path, tmp: Path, *options, height: int = 2000):
    profile = tmp / f"profile-{page.stem}-{len(options)}"
    done = subprocess.run([chromium, *OFFLINE, f"--user-data-dir={profile}", f"--window-size={WIDTH},{height}",
                           *options, page.as_uri()], capture_output=True, text=True, timeout=180)
    return done


def _outside(text: str) -> list[str]:
    """The attributes of the page's own markup that would load something from a server (the
    inlined scripts aside: BokehJS names URLs in its code, for links it never follows itself)."""
    import re

    markup = re.sub(r"<script[^>]*>.*?</script>", "", text, flags=re.S)
    return re.findall(r"""(?:src|href)\s*=\s*["']?\s*(?:https?:)?//[^"' >]*""", markup, flags=re.I)


def open_report(chromium, report: Path, tmp: Path) -> dict:
    """The probe's findings on a copy of ``report``, and its screenshot as an array (``shot``)."""
    text = report.read_text(encoding="utf-8")
    assert "<head>" in text
    copy = report.with_name("probed-report.html")
    copy.write_text(text.replace("<head>", "<head>" + PROBE, 1), encoding="utf-8")
    dom = _browse(chromium, copy, tmp, "--dump-dom")
    assert dom.returncode == 0, dom.stderr[-2000:]
    marker = dom.stdout.split('<pre id="pptc-probe">', 1)
    assert len(marker) == 2, "the probe did not run (the page's scripts did not finish loading)"
    found = json.loads(marker[1].split("</pre>", 1)[0].replace("&quot;", '"').replace("&amp;", "&")
                       .replace("&lt;", "<").replace("&gt;", ">"))
    found["outside"] = _outside(text)
    found["uncaught"] = [line for line in dom.stderr.splitlines() if "CONSOLE" in line and "Uncaught" in line]
    shot = tmp / f"{report.parent.name}.png"
    done = _browse(chromium, copy, tmp, f"--screenshot={shot}", height=min(int(found["height"]) + 20, 16000))
    assert done.returncode == 0 and shot.is_file(), done.stderr[-2000:]
    import matplotlib.image

    found["shot"] = (matplotlib.image.imread(shot)[..., :3] * 255).astype(np.int16)
    copy.unlink()
    return found


def drawn(shot: np.ndarray, box, margin: int = 40) -> int:
    """How many pixels of a box (the right ``margin`` aside: Bokeh's toolbar) are in colour: lines,
    points, a figure's marks (grey axes, grid and text do not count)."""
    x, y, w, h = (int(round(v)) for v in box)
    area = shot[max(y, 0):y + h, max(x, 0):x + max(w - margin, 1)]
    if area.size == 0:
        return 0
    return int(np.count_nonzero(area.max(axis=2) - area.min(axis=2) > 25))


def check_page(found: dict, plots: int, images: int = 0, rows: int | None = None) -> None:
    assert found["errors"] == [] and found["uncaught"] == [], (found["errors"], found["uncaught"])
    assert found["requests"] == [] and found["outside"] == [], (found["requests"], found["outside"])
    assert found["status"] and len(found["status"]) > 20
    assert found["tables"] >= 1
    assert len(found["plots"]) >= plots, found["plots"]
    for i, p in enumerate(found["plots"]):
        assert p["canvases"] >= 1, f"plot {i} has no canvas"
        assert p["box"][2] > 300 and p["box"][3] > 150, p
        assert drawn(found["shot"], p["box"]) > 150, f"plot {i} looks blank: {drawn(found['shot'], p['box'])}"
    assert len(found["images"]) >= images
    for i, im in enumerate(found["images"]):
        assert im["loaded"], f"figure {i} did not load"
        assert drawn(found["shot"], im["box"], margin=0) > 200, f"figure {i} looks blank"
    if rows is not None:
        assert found["sortable"] and found["sortable"][0] == rows, found["sortable"]


@pytest.fixture(scope="module")
def folders(built_fmus, third_party_fmus, tmp_path_factory):
    base = tmp_path_factory.mktemp("reports")
    out = {}
    assert main(["run", str(SCENARIOS / "example1.toml"), "--stop", "5", "--out", str(base / "ok"), "--quiet",
                 "--no-figures"]) == 0
    out["ok"] = base / "ok"
    assert main(["run", str(SCENARIOS / "example1.toml"), "--set", "plant.x1_0=0.05", "--stop", "1", "--out",
                 str(base / "violated"), "--quiet", "--no-figures"]) == 3
    out["violated"] = base / "violated"
    failing = base / "failing.toml"
    failing.write_text(f"""
connections = [ {{ from = "source.u", to = "bad.u" }}, {{ from = "bad.y", to = "lag.u" }} ]
[experiment]
stop = 1.0
step = 0.01
[instances.source]
fmu = "{third_party_fmus['source']}"
[instances.bad]
fmu = "{third_party_fmus['failing']}"
parameters = {{ fail_at = 0.3, mode = 0 }}
[instances.lag]
fmu = "{third_party_fmus['lag']}"
""")
    assert main(["run", str(failing), "--out", str(base / "error"), "--quiet"]) == 4
    out["error"] = base / "error"
    return base, out


def test_the_reports_of_runs_that_held_violated_and_failed_in_a_browser(chromium, folders, tmp_path):
    base, out = folders
    ok = open_report(chromium, out["ok"] / "report.html", tmp_path)
    check_page(ok, plots=6)
    assert "ended ok" in ok["status"]
    violated = open_report(chromium, out["violated"] / "report.html", tmp_path)
    check_page(violated, plots=6)
    assert "bound was violated at t = " in violated["status"]
    error = open_report(chromium, out["error"] / "report.html", tmp_path)
    check_page(error, plots=1)
    assert "failed at t = 0.3 s in instance 'bad', call fmi2DoStep" in error["status"]


STUDY = f"""
name = "report-study"
scenario = "{SCENARIOS / 'example1.toml'}"
[run]
stop = 2.0
decimation = 10
keep_results = true
[criteria]
max_abs_v = 60.0
[[sweep]]
name = "iota"
[[sweep.axis]]
parameter = "plant.iota"
values = [0.5, 1.0, 1.5]
relative = true
[find_max_step]
low = 2e-3
high = 2e-2
ratio = 2.0
resolution = 0.2
"""

TUNE = f"""
name = "report-tune"
scenario = "{SCENARIOS / 'example2.toml'}"
seed = 1
[run]
stop = 2.0
decimation = 10
[[tune]]
parameter = "controller.k1"
low = 0.2
high = 200.0
scale = "log"
[[tune]]
parameter = "controller.r1"
low = 0.01
high = 10.0
scale = "log"
[objective]
rms_e1_last_10s = 1.0
over_draws = "mean"
[robustness]
samples = 2
seed = 1
[[robustness.axis]]
parameter = "plant.iota"
low = 0.8
high = 1.2
relative = true
[budget]
evaluations = 30
population = 5
"""


def test_the_reports_of_a_study_a_scan_and_a_tune_in_a_browser(chromium, built_fmus, tmp_path):
    (tmp_path / "study.toml").write_text(STUDY)
    (tmp_path / "tune.toml").write_text(TUNE)
    assert main(["sweep", str(tmp_path / "study.toml"), "--out", str(tmp_path / "study"), "--workers", "2",
                 "--quiet"]) == 0
    study = open_report(chromium, tmp_path / "study" / "report.html", tmp_path)
    check_page(study, plots=1, images=2, rows=3)
    assert "3 points (fmu engine)" in study["status"] and "the criteria held in" in study["status"]
    points = sorted((tmp_path / "study" / "points").iterdir())        # they kept their rows: a report each
    text = (tmp_path / "study" / "report.html").read_text()
    assert len(points) == 3 and all(f'href="points/{p.name}/report.html"' in text for p in points)
    point = open_report(chromium, points[0] / "report.html", tmp_path)
    check_page(point, plots=6)
    assert "the study&#x27;s [criteria]" in (points[0] / "report.html").read_text()    # its row of points.csv
    assert main(["sweep", str(tmp_path / "study.toml"), "--out", str(tmp_path / "scan"), "--find-max-step",
                 "--workers", "2", "--quiet"]) == 0
    scan = open_report(chromium, tmp_path / "scan" / "report.html", tmp_path)
    check_page(scan, plots=2, images=1)
    assert scan["status"].startswith("A scan of the communication step")
    code = main(["tune", str(tmp_path / "tune.toml"), "--out", str(tmp_path / "tune"), "--workers", "2", "--quiet"])
    assert code in (0, 3)
    for name, kind in (("start", "controller.k1=2"), ("best", None)):
        values = json.loads((tmp_path / "tune" / "tune.json").read_text())["best"]["values"]
        sets = [f"controller.k1={values['controller.k1']!r}", f"controller.r1={values['controller.r1']!r}"] \
            if kind is None else ["controller.k1=2", "controller.r1=1"]
        assert main(["run", str(tmp_path / "tune" / "tuned.toml"), *[a for s in sets for a in ("--set", s)],
                     "--out", str(tmp_path / "tune" / name), "--quiet", "--no-figures", "--no-report"]) in (0, 3)
    assert main(["report", str(tmp_path / "tune"), "--quiet"]) == 0
    tune = open_report(chromium, tmp_path / "tune" / "report.html", tmp_path)
    check_page(tune, plots=4, images=1)
    assert tune["status"].startswith("Best design controller.k1 = ")
    assert (tmp_path / "tune" / "check" / "report.html").is_file()


def test_the_blank_check_tells_an_empty_plot_from_a_drawn_one(chromium, tmp_path):
    """The measure of the tests above: a plot with no values to draw (its axes, grid and legend only)
    counts below the threshold, the same plot with a line well above it."""
    from pptc.report.page import Page
    from pptc.report.plots import Line, time_plot

    t = np.linspace(0.0, 1.0, 200)
    page = Page("blank and drawn")
    page.add('<p id="status">one plot without values, one with a sine</p><table><tr><td>x</td></tr></table>')
    page.plot(time_plot("nothing", t, [Line("nan", np.full_like(t, np.nan))], "y"))
    page.plot(time_plot("a sine", t, [Line("sin", np.sin(6 * t))], "y"))
    (tmp_path / "page").mkdir()
    (tmp_path / "page" / "report.html").write_text(page.render())
    found = open_report(chromium, tmp_path / "page" / "report.html", tmp_path)
    blank, line = (drawn(found["shot"], p["box"]) for p in found["plots"])
    assert blank < 150 < line, (blank, line)
