"""The package's shape (docs/design.md, Layout): folders of at most 12 modules, no module name
used twice, no function longer than 60 lines, and core free of rclpy."""
import ast
from collections import Counter
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / 'formation_control'
MODULES = sorted(p for p in PACKAGE.rglob('*.py') if p.stem != '__init__')


def test_no_folder_holds_more_than_12_modules():
    per_folder = Counter(p.parent for p in MODULES)
    crowded = {str(f.relative_to(PACKAGE)): n for f, n in per_folder.items() if n > 12}
    assert not crowded, crowded


def test_no_two_modules_share_a_name():
    names = Counter(p.stem for p in MODULES)
    assert [n for n, count in names.items() if count > 1] == []


def _long_functions(path: Path, limit: int):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if (body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                    and isinstance(body[0].value.value, str) and len(body) > 1):
                body = body[1:]                               # the docstring aside
            lines = body[-1].end_lineno - body[0].lineno + 1
            if lines > limit:
                yield f'{path.relative_to(PACKAGE)}:{node.lineno} {node.name} {lines}'


def test_no_function_is_longer_than_60_lines():
    long = [f for p in MODULES for f in _long_functions(p, 60)]
    assert not long, long


def test_core_imports_neither_rclpy_nor_the_nodes():
    bad = []
    for path in (PACKAGE / 'core').rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ''] if isinstance(node, ast.ImportFrom) else [])
            bad += [f'{path.relative_to(PACKAGE)}: {n}' for n in names
                    if n.split('.')[0] in ('rclpy', 'rcl_interfaces')]
    assert not bad, bad


def test_the_compiled_kernels_name_every_source_they_inline():
    """numba's cache is keyed on the defining file only: the kernels' source lists (whose
    change drops the cache) name files that exist, and every module with jitable functions."""
    from formation_control.core._jit import CORE_DIR
    from formation_control.core.control.safety import FILTER_SOURCES
    from formation_control.core.simulation.simulator import KERNEL_SOURCES
    for name in KERNEL_SOURCES + FILTER_SOURCES:
        assert (CORE_DIR / name).is_file(), name
    jitted = sorted(str(p.relative_to(CORE_DIR)) for p in CORE_DIR.rglob('*.py')
                    if '@jitable' in p.read_text() and p.name != '_jit.py')
    assert set(jitted) <= set(KERNEL_SOURCES), jitted


def test_no_module_of_the_package_is_ignored_by_git():
    """A module a .gitignore pattern hides is missing from every clean clone (CI's too)."""
    import shutil
    import subprocess
    if shutil.which('git') is None or not (PACKAGE.parent / '.git').exists():
        import pytest
        pytest.skip('not a git checkout')
    files = [str(p.relative_to(PACKAGE.parent)) for p in PACKAGE.rglob('*.py')]
    ignored = subprocess.run(['git', 'check-ignore', '--no-index', *files],
                             cwd=PACKAGE.parent, capture_output=True, text=True).stdout.split()
    assert ignored == []
