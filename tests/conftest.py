"""Shared fixtures: the FMUs are built once per test worker into a temporary folder.

``PPTC_FMU_DIR`` points there too, so that ``pptc run`` in the tests uses (and, if
needed, builds) the built-in FMUs in that folder, never in the working tree; ``PPTC_EXTRACT_DIR``
points the extraction cache at a folder of the session's.
"""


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
