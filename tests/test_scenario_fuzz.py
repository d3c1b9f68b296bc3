"""Property: a mutated valid scenario either runs cleanly or fails with exit 2 and one line, never a traceback."""

import copy
import tomllib

from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from pptc.cli import main
from mini_scenario import BASE
from toml_writer import dumps

VALUES = st.one_of(st.integers(-3, 3), st.floats(allow_nan=True, allow_infinity=True), st.booleans(),
                   st.text(max_size=8), st.just([]), st.just({}), st.lists(st.text(max_size=5), max_size=2),
                   st.sampled_from(["plant.x1", "controller.v", "PptcPlantExample2", "jacobi", "x.y.z"]))


def _paths(node, prefix=()):
    """Every (container path, key or index) in the data."""
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for k, v in items:
        yield prefix, k
        yield from _paths(v, prefix + (k,))


def _container(data, prefix):
    for k in prefix:
        data = data[k]
    return data


MUTATION = st.tuples(st.integers(0, 10_000), st.sampled_from(["delete", "rename", "replace"]), VALUES)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(mutations=st.lists(MUTATION, min_size=1, max_size=3))
def test_mutated_scenarios_never_crash(tmp_path_factory, built_fmus, mutations):
    data = tomllib.loads(BASE)
    for pick, op, value in mutations:
        paths = list(_paths(data))
        if not paths:
            break
        prefix, key = paths[pick % len(paths)]
        parent = _container(data, prefix)
        if op == "delete" or (op == "rename" and isinstance(parent, list)):
            parent.pop(key)
        elif op == "rename":
            parent[f"{key}x"] = parent.pop(key)
        else:
            parent[key] = copy.deepcopy(value)
    tmp = tmp_path_factory.mktemp("fuzz")
    path = tmp / "mutated.toml"
    path.write_text(dumps(data))
    import io
    import contextlib

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["run", str(path), "--out", str(tmp / "run"), "--quiet", "--no-figures",
                     "--stop", "0.02", "--step", "0.001"])
    text = err.getvalue()
    event(f"exit {code}")
    assert "Traceback" not in text
    assert code in (0, 2, 3, 4), (code, text)
    if code == 2:
        assert text.startswith("pptc run: error: ") and text.count("\n") == 1, text
    else:
        assert (tmp / "run" / "summary.json").is_file()
