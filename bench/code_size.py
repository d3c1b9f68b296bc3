"""Longest functions and modules and the median function length of a source tree (ast line counts).

    python bench/code_size.py [TREE]        # default: this repository
"""
import ast, sys, pathlib
root = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else pathlib.Path(__file__).resolve().parent.parent
funcs, mods = [], []
for d in ("plant", "controller", "reference", "fmus", "pptc"):
    for p in (root / d).rglob("*.py"):
        text = p.read_text()
        mods.append((len(text.splitlines()), str(p.relative_to(root))))
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                funcs.append((node.end_lineno - node.lineno + 1, f"{p.relative_to(root)}:{node.name}"))
funcs.sort(reverse=True); mods.sort(reverse=True)
import statistics
print("longest functions:", funcs[:5]); print("median function:", statistics.median(f[0] for f in funcs))
print("longest modules:", mods[:3])
