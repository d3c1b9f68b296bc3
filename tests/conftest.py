"""Shared fixtures: the FMUs are built once per test worker into a temporary folder.

``PPTC_FMU_DIR`` points there too, so that ``pptc run`` in the tests uses (and, if
needed, builds) the built-in FMUs in that folder, never in the working tree; ``PPTC_EXTRACT_DIR``
points the extraction cache at a folder of the session's.

The slowest deterministic references (the oracles' 50 s runs, ``pptc run`` at fine steps) are
computed once a session (a worker's, under xdist: the tests that share one are in one
``xdist_group``) by the fixtures that give them, and shared by every test that asks for the same
one; the tests only read them.
"""

import functools

import pytest


@pytest.fixture(scope="session", autouse=True)
def extraction_cache(tmp_path_factory):
    """The extracted FMUs of this test session go to a folder of its own (``PPTC_EXTRACT_DIR``, seen
    by the processes the tests start too), not to the user's cache."""
    folder = tmp_path_factory.mktemp("extracted")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("PPTC_EXTRACT_DIR", str(folder))
        yield folder


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory):
    """``{name: path}`` of every built-in FMU, freshly built for this session; ``PPTC_FMU_DIR`` points
    there for the session and is restored afterwards."""
    from pptc.fmubuild import VARIANTS, build_all

    out = tmp_path_factory.mktemp("fmus")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("PPTC_FMU_DIR", str(out))
        yield {p.stem: p for p in build_all(out, force=True, names=[v.name for v in VARIANTS], log=lambda *_: None)}


@pytest.fixture(scope="session")
def third_party_fmus(tmp_path_factory):
    """``{name: path}`` of the small FMUs in tests/fmus_for_tests (not the project's)."""
    import sys
    from pathlib import Path

    from pythonfmu import FmuBuilder

    from pptc.fmubuild.unload_hook import disable_unload_hook

    out = tmp_path_factory.mktemp("third_party_fmus")
    here = Path(__file__).parent / "fmus_for_tests"
    saved = list(sys.path)
    fmus = {}
    try:
        for script in sorted(here.glob("pptc_test_*.py")):
            path = FmuBuilder.build_FMU(script, dest=out, needsExecutionTool=False)
            disable_unload_hook(Path(path))     # as pptc build does: no double free at process exit
            fmus[script.stem.removeprefix("pptc_test_")] = Path(path)
    finally:
        sys.path[:] = saved
    return fmus


@pytest.fixture(scope="session")
def continuous_run():
    """``continuous_run(name)``: the continuous (LSODA) oracle on paper example ``name`` over 50 s
    (:func:`pptc.oracle.simulate_continuous`), the slowest reference of the suite; each once a session."""
    from pptc.oracle import make_case, simulate_continuous

    @functools.lru_cache(maxsize=None)
    def run(name: str):
        return simulate_continuous(make_case(name), 50.0)
    return run


@pytest.fixture(scope="session")
def sampled_run():
    """``sampled_run(name, h, t_stop=50.0)``: the sampled-data oracle on paper example ``name`` at step
    ``h`` (:func:`pptc.oracle.simulate_sampled`); each once a session."""
    from pptc.oracle import make_case, simulate_sampled

    @functools.lru_cache(maxsize=None)
    def run(name: str, h: float, t_stop: float):
        return simulate_sampled(make_case(name), h, t_stop)
    return lambda name, h, t_stop=50.0: run(name, float(h), float(t_stop))


@pytest.fixture(scope="session")
def scenario_run(built_fmus, tmp_path_factory):
    """``scenario_run(name, order=None, step=None, stop=None)``: the folder of ``run_scenario`` on
    ``scenarios/<name>.toml`` with those overrides (None: the scenario's own), without figures; each
    run once a session (the key is the scenario as run: an order given or the scenario's is one run)."""
    from pathlib import Path

    from pptc.config.scenario import load_scenario
    from pptc.fmubuild import BUILTIN_NAMES
    from pptc.runner.execute import run_scenario

    scenarios = Path(__file__).resolve().parent.parent / "scenarios"
    folder = tmp_path_factory.mktemp("scenario_runs")

    @functools.lru_cache(maxsize=None)
    def run(name: str, order: str, step: float, stop: float) -> Path:
        sc = load_scenario(scenarios / f"{name}.toml", BUILTIN_NAMES).with_overrides(order=order, step=step, stop=stop)
        out = folder / f"{name}-{order}-{step!r}-{stop!r}"
        out.mkdir()
        run_scenario(sc, out, quiet=True, figures=False)
        return out

    def scenario_run(name: str, order=None, step=None, stop=None) -> Path:
        sc = load_scenario(scenarios / f"{name}.toml", BUILTIN_NAMES).with_overrides(order=order, step=step, stop=stop)
        return run(name, sc.order, float(sc.step), float(sc.stop))
    return scenario_run


@pytest.fixture(scope="session")
def swept(built_fmus, tmp_path_factory):
    """``swept(study_text, *options)``: ``(exit code, folder)`` of ``pptc sweep`` on a study file of that
    text with those options (``--out`` aside), each sweep once a session. The folder is shared: a test
    that changes it works on a copy."""
    from pptc.cli import main

    folder = tmp_path_factory.mktemp("sweeps")

    @functools.lru_cache(maxsize=None)
    def sweep(text: str, options: tuple):
        here = folder / str(len(list(folder.iterdir())))
        here.mkdir()
        (here / "study.toml").write_text(text)
        return main(["sweep", str(here / "study.toml"), *options, "--out", str(here / "out")]), here / "out"
    return lambda text, *options: sweep(text, options)
