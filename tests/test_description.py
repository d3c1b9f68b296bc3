"""Plant description files: the whitelist parser, every error class, and the generated right-hand side."""

import ast

import numpy as np
import pytest

from tree_walk import walk
from pptc.plant import DescriptionError, StrictFeedbackModel, load_description, parse_description
from pptc.plant.expressions import FUNCTIONS, ExpressionError, parse_expression

GOOD = {"name": "MyPlant4", "f": ["0", "0.1*sin(x2)", "-a*x3", "0.5*cos(x1) - x4"],
        "tau": ["0", "0", "0", "0.1*sin(t)"], "parameters": {"a": 1.5}}


def _with(**changes):
    data = {**GOOD, **changes}
    return {k: v for k, v in data.items() if v is not None}


# -- the whitelist ---------------------------------------------------------------------------------
@pytest.mark.parametrize("text, message", [
    ("x1.real", "attribute access"),
    ("().__class__", "attribute access"),
    ("__import__('os')", "unknown function '__import__'"),
    ("eval('1')", "unknown function 'eval'"),
    ("open('/etc/passwd')", "unknown function 'open'"),
    ("(lambda: 1)()", "only calls of the named functions"),
    ("lambda: 1", "lambda"),
    ("[x1 for x1 in (1, 2)]", "comprehensions"),
    ("sum(x1 for x1 in (1, 2))", "unknown function 'sum'"),
    ("x1[0]", "subscripts"),
    ("x1 if x1 > 0 else 0", "conditional"),
    ("x1 < 2", "comparisons"),
    ("x1 and x2", "'and'/'or'"),
    ("'text'", "is not a number"),
    ("x1 ^ 2", "'^' (use '**' for powers)"),
    ("x1 // 2", "'//'"),
    ("~x1", "unary operator"),
    ("sin(x1, x2)", "exactly one positional argument"),
    ("sin(x=x1)", "exactly one positional argument"),
    ("sin", "without calling it"),
    ("sine(x1)", "did you mean 'sin'?"),
    ("x5", "unknown name 'x5'"),
    ("1e999", "not finite"),
    ("", "is empty"),
    ("x1 +", "not a valid expression"),
    ("-" * 9000 + "x1", "nested too deeply"),
    ("(" * 1000 + "x1" + ")" * 1000, "too many nested parentheses"),
    ("x1" * 6000, "characters long"),
    ("x1 := 2", "not a valid expression"),
    ("True", "is not a number"),
])
def test_whitelist_refuses(text, message):
    with pytest.raises(ExpressionError, match=None) as info:
        parse_expression(text, {"x1", "x2", "t"})
    assert message in str(info.value), str(info.value)


def test_whitelist_accepts_every_function_and_operator():
    for name in FUNCTIONS:
        parse_expression(f"{name}(0.5*x1)", {"x1"})
    expr = parse_expression("-(x1 + 2)**2 / 3 - +x1 * pi", {"x1"})
    assert expr.names == {"x1", "pi"}


# -- description errors ------------------------------------------------------------------------------
@pytest.mark.parametrize("data, where, message", [
    (_with(colour="red"), "colour", "unknown key"),
    (_with(taus=["0"]), "taus", "did you mean 'tau'?"),
    (_with(f=None), "f", "is required"),
    (_with(f=[]), "f", "non-empty array"),
    (_with(f="x1"), "f", "non-empty array"),
    (_with(f=["0", "x3", "0", "0"]), "f[1] (f_2)", "may depend on x1..x2 only"),
    (_with(f=["x2", "0", "0", "0"]), "f[0] (f_1)", "may depend on x1 only ("),
    (_with(f=["0", "b*x2", "0", "0"]), "f[1] (f_2)", "unknown name 'b'"),
    (_with(f=["0", "0", "0", "t"]), "f[3] (f_4)", "unknown name 't'"),
    (_with(f=["0", "0", "0", "x1.imag"]), "f[3] (f_4)", "attribute access"),
    (_with(tau=["x1", "0", "0", "0"]), "tau[0] (tau_1)", "unknown name 'x1'"),
    (_with(tau=["0"] * 5), "tau", "at most 4"),
    (_with(tau=["0", "0", "0", "0.1*sine(t)"]), "tau[3] (tau_4)", "did you mean 'sin'?"),
    (_with(f=["0", "0", "0", 7j if False else None][:3] + [[1]]), "f[3] (f_4)", "string expression"),
    (_with(x0=[0, 0]), "x0", "array of 4 numbers"),
    (_with(x0=[0, 0, "a", 0]), "x0[2]", "must be a number"),
    (_with(x0=[0, 0, float("nan"), 0]), "x0[2]", "finite"),
    (_with(max_substep=0), "max_substep", "> 0"),
    (_with(max_substep="1e-3"), "max_substep", "must be a number"),
    (_with(name="my plant"), "name", "identifier"),
    (_with(name="1plant"), "name", "identifier"),
    (_with(name="x" * 65), "name", "identifier"),
    (_with(description=3), "description", "string"),
    (_with(parameters={"x1": 2.0}), "parameters.x1", "reserved"),
    (_with(parameters={"x2_0": 2.0}), "parameters.x2_0", "reserved"),
    (_with(parameters={"iota": 2.0}), "parameters.iota", "reserved"),
    (_with(parameters={"sin": 2.0}), "parameters.sin", "reserved"),
    (_with(parameters={"_a": 2.0}), "parameters._a", "letter"),
    (_with(parameters={"a": "1.5"}), "parameters.a", "must be a number"),
    (_with(parameters={"a": True}), "parameters.a", "must be a number"),
    (_with(parameters=[1]), "parameters", "table"),
    (_with(hysteresis={"iota": 0.1}), "hysteresis", "iota must be > Lambda"),
    (_with(hysteresis={"hbar": -1.0}), "hysteresis", "hbar must be > 0"),
    (_with(hysteresis={"lambda": 0.3}), "hysteresis.lambda", "did you mean 'Lambda'?"),
    (_with(hysteresis={"hbar": float("inf")}), "hysteresis.hbar", "finite"),
    (_with(f=["0"] * 33), "f", "at most 32"),
])
def test_description_errors_name_the_key(data, where, message):
    with pytest.raises(DescriptionError) as info:
        parse_description(data, "my.toml")
    err = info.value
    assert err.source == "my.toml" and err.where == where, str(err)
    assert message in err.problem, str(err)
    assert str(err).startswith(f"my.toml: {where}: ") and "\n" not in str(err)


def test_description_files_are_checked_before_parsing(tmp_path):
    missing = tmp_path / "missing.toml"
    with pytest.raises(DescriptionError, match="no such file"):
        load_description(missing)
    with pytest.raises(DescriptionError, match="not a regular file"):
        load_description(tmp_path)
    big = tmp_path / "big.toml"
    big.write_text("# " + "x" * (1 << 20))
    with pytest.raises(DescriptionError, match="larger than"):
        load_description(big)
    binary = tmp_path / "bin.toml"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(DescriptionError, match="UTF-8"):
        load_description(binary)
    bad = tmp_path / "bad.toml"
    bad.write_text("f = [")
    with pytest.raises(DescriptionError, match="not valid TOML"):
        load_description(bad)
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + b'f = ["0", "0"]\n')
    assert load_description(bom).name == "bom"      # the file name by default; a BOM is fine


# -- the generated right-hand side against an independent tree walker ---------------------------------


@pytest.mark.parametrize("data", [
    GOOD,
    {"f": ["-1.5*x1", "-x1", "-50*x3"], "tau": ["d*sin(t)", "0.04*sin(t)", "0.1*sin(t)"], "parameters": {"d": 0.7}},
    {"f": ["0", "-2*x1 - x2 - x1**3"], "tau": ["0.4*sin(t)", "0.01*sin(t)"]},
    {"f": ["abs(x1) - (x1 - 2*(x1 + 1))", "tanh(x1*x2)/(1 + x2**2) - exp(-x1**2)*cosh(0.1*x2)",
           "sqrt(1 + x3**2) - log(2 + sin(x1)**2) + atan(x2) - tan(0.1*x3) + sinh(0.01*x1)"],
     "tau": ["0", "-(cos(t) + cos(t))", "pi*cos(2*t) - -b"], "parameters": {"b": -0.25}},
])
def test_generated_rhs_equals_equation_1(data):
    desc = parse_description({"name": "P", **data})
    model = StrictFeedbackModel(desc)
    n = desc.order
    f = [parse_expression(text, {f"x{i}" for i in range(1, n + 1)} | set(desc.parameters)).tree for text in desc.f]
    tau = [parse_expression(text, {"t"} | set(desc.parameters)).tree for text in desc.tau]
    rng = np.random.default_rng(4)
    for _ in range(300):
        x = list(rng.normal(scale=2.0, size=n))
        t, aleph = float(rng.uniform(0, 50)), float(rng.normal(scale=30))
        env = {**desc.parameters, **{f"x{i + 1}": xi for i, xi in enumerate(x)}, "t": t}
        want = [(x[i + 1] if i < n - 1 else aleph) + walk(f[i], env) + walk(tau[i], env) for i in range(n)]
        assert model.rhs(t, x, aleph) == pytest.approx(want, rel=1e-13, abs=1e-13)


def test_generated_source_holds_only_whitelisted_names():
    desc = parse_description({"name": "P", **GOOD})
    code = compile(desc.rhs_source(), "<test>", "exec")
    names = set(code.co_names)
    for const in code.co_consts:
        if hasattr(const, "co_names"):
            names |= set(const.co_names)
            for inner in const.co_consts:
                if hasattr(inner, "co_names"):
                    names |= set(inner.co_names)
    assert names <= {"_make", "rhs"} | {f"_f_{fn}" for fn in FUNCTIONS}, names


def test_parameters_are_bound_and_checked():
    desc = parse_description({"name": "P", **GOOD})
    base = StrictFeedbackModel(desc).rhs(0.0, [0.0, 0.0, 1.0, 0.0], 0.0)
    other = StrictFeedbackModel(desc, {"a": 3.0}).rhs(0.0, [0.0, 0.0, 1.0, 0.0], 0.0)
    assert base[2] == -1.5 and other[2] == -3.0
    with pytest.raises(ValueError, match="no parameter 'b'"):
        desc.make_rhs({"b": 1.0})


@pytest.mark.parametrize("text", ["-x1**2", "(-x1)**2", "x1**-x2", "x1**x2**2", "(x1**x2)**2", "a - (-x2)",
                                  "x1 / x2 * 3", "x1 / (x2 * 3)", "-(x1 + x2)", "x1 - (x2 - 1)", "--x1",
                                  "2**-(x1 + 1)", "sin(-x1)**2 - cos(x2)*-1", "x1*-x2", "+x1 - +x2"])
def test_printed_source_has_the_same_tree(text):
    """The printer adds only the parentheses the tree needs: re-parsing its output gives the same tree."""
    from pptc.plant.codeform import print_expr
    from pptc.plant.expressions import Emitter

    expr = parse_expression(text, {"x1", "x2", "a"})
    printed = print_expr(Emitter({"x1": "x1", "x2": "x2", "a": "a"}).emit(expr.tree))

    def canonical(tree):     # constants as floats, unary plus dropped: what the printer writes
        class Norm(ast.NodeTransformer):
            def visit_Constant(self, node):
                return ast.Constant(float(node.value))

            def visit_Name(self, node):
                return ast.Name(node.id.removeprefix("_f_"), node.ctx)

            def visit_UnaryOp(self, node):
                self.generic_visit(node)
                return node.operand if isinstance(node.op, ast.UAdd) else node
        return ast.dump(Norm().visit(tree))

    assert canonical(ast.parse(printed, mode="eval").body) == canonical(ast.parse(text, mode="eval").body), printed


def test_long_sums_and_products_compile():
    n = 150
    desc = parse_description({"name": "P", "f": ["0", " + ".join(["x1*x2"] * n) + " - " + "*".join(["x2"] * n)]})
    assert StrictFeedbackModel(desc).rhs(0.0, [1.0, 1.0], 0.0) == [1.0, n - 1.0]


@pytest.mark.parametrize("data", [
    GOOD,
    {"f": ["-1.5*x1", "-x1", "-50*x3"], "tau": ["d*sin(t)", "0.04*sin(t)", "0.1*sin(t)"], "parameters": {"d": 0.7}},
    {"f": ["0", "-2*x1 - x2 - x1**3"], "tau": ["0.4*sin(t)", "0.01*sin(t)"]},
    {"f": ["-x1"]},
    {"f": ["abs(x1) - x1", "tanh(x1*x2)", "sqrt(1 + x3**2) - exp(-x1**2)", "0", "-x5"],
     "tau": ["cos(t)", "0", "sin(2*t) + sin(2*t)", "0", "b"], "parameters": {"b": 0.3}},
])
def test_generated_rk4_is_the_generic_rk4_to_the_bit(data):
    from pptc.plant.integrate import rk4_advance, rk4_advance_generic

    model = StrictFeedbackModel(parse_description({"name": "P", **data}))
    rng = np.random.default_rng(7)
    for _ in range(200):
        x = list(rng.normal(scale=2.0, size=model.order))
        t, aleph = float(rng.uniform(0, 50)), float(rng.normal(scale=30))
        h, substeps = float(rng.choice([1e-3, 2.5e-4, 7.3e-3])), int(rng.integers(1, 6))
        want = rk4_advance(model.rhs, t, x, aleph, h, substeps)
        assert model.advance(t, x, aleph, h, substeps) == want == rk4_advance_generic(model.rhs, t, x, aleph, h,
                                                                                      substeps)
