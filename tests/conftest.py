"""Shared fixtures: the FMUs are built once per test worker into a temporary folder."""

import pytest


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory):
    """``{name: path}`` of every built-in FMU, freshly built for this session."""
    from pptc.build import build_all

    out = tmp_path_factory.mktemp("fmus")
    return {p.stem: p for p in build_all(out, force=True, log=lambda *_: None)}
