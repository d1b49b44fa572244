"""Functions longer than a limit (default 120 lines) in a source tree, longest first (issue 20).

Run:  .venv/bin/python bench/long_functions.py pcrecon [LIMIT]
"""
import ast, sys
from pathlib import Path
limit = int(sys.argv[2]) if len(sys.argv) > 2 else 120
rows = []
for f in sorted(Path(sys.argv[1]).rglob("*.py")):
    try:
        tree = ast.parse(f.read_text())
    except SyntaxError:
        continue
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            n = node.end_lineno - node.lineno + 1
            if n > limit:
                rows.append((n, f"{f}:{node.lineno}", node.name))
for n, where, name in sorted(rows, reverse=True):
    print(f"{n:5d}  {where}  {name}")
print(f"{len(rows)} functions over {limit} lines")
