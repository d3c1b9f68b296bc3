"""Parameters that set the work or memory of a step are bounded before the run starts (issue 24.1)."""

from pathlib import Path

import pytest

from pptc.cli import main
from pptc.controller.parameters import MAX_WEIGHTS, ControllerParameters

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


@pytest.mark.parametrize("n, m", [(3, 3), (8, 3), (8, 5)])
def test_the_weights_are_counted_as_the_law_builds_them(n, m):
    from pptc.controller.law import make_bases

    p = ControllerParameters(k=(2.0,) * n, r=(1.0,) * n, m=m)
    assert p.weights == sum(b.size for b in make_bases(p)) <= MAX_WEIGHTS


@pytest.mark.parametrize("changes, words", [
    ({"m": 200}, ["m (MTN order) = 200", "1394200 adaptive weights", f"at most {MAX_WEIGHTS}"]),
    ({"approximator": "rbf", "rbf_centres": (40, 40, 40)}, ["rbf_centres = [40, 40, 40]", "65640 adaptive weights"]),
])
def test_a_basis_too_large_is_refused_before_anything_is_built(changes, words):
    with pytest.raises(ValueError) as info:
        ControllerParameters(k=(2.0,) * 3, r=(1.0,) * 3, **changes)
    assert all(w in str(info.value) for w in words) and "\n" not in str(info.value)


def test_pptc_run_with_a_huge_mtn_order_is_one_line_and_exit_2(tmp_path, built_fmus, capsys):
    """Before: --set controller.m=200 reached 5.7 GB before a MemoryError."""
    code = main(["run", str(SCENARIOS / "example1.toml"), "--set", "controller.m=200", "--out", str(tmp_path / "r"),
                 "--quiet", "--no-figures"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "m (MTN order) = 200" in err and f"at most {MAX_WEIGHTS}" in err
