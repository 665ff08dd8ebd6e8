"""The layout's rules that the import-linter contract (pyproject.toml, run by make test)
does not state: no module of the package imports another inside a function, and no
source file grows past ~600 lines (docs/design.md)."""

import ast
from pathlib import Path

SRC = Path(__file__).parents[1] / "src" / "wakeflutter"
# the deferred imports: the compiled kernels load numba (optional, slow) on first use
ALLOWED = {("core/stability.py", "kernels"), ("core/aero.py", "aero_kernel")}
MAX_LINES = 620     # "no source file over ~600 lines" (issue #13)


def _function_level_package_imports(path: Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        for inner in ast.walk(node):
            if isinstance(inner, ast.ImportFrom) and (
                    inner.level > 0 or (inner.module or "").startswith("wakeflutter")):
                yield inner.lineno, ".".join(filter(None, [inner.module])) or \
                    ",".join(a.name for a in inner.names)
            elif isinstance(inner, ast.Import):
                for a in inner.names:
                    if a.name.startswith("wakeflutter"):
                        yield inner.lineno, a.name


def test_no_function_level_imports_of_the_package():
    found = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).as_posix()
        for line, name in _function_level_package_imports(path):
            if (rel, name) not in ALLOWED:
                found.append(f"{rel}:{line} imports {name} inside a function")
    assert not found, "\n".join(found)


def test_no_source_file_is_over_the_size_limit():
    big = {path.relative_to(SRC).as_posix(): n for path in SRC.rglob("*.py")
           if (n := len(path.read_text().splitlines())) > MAX_LINES}
    assert not big, big
