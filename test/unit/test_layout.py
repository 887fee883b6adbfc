"""The package's shape (docs/design.md, Layout): folders of at most 12 modules, modules of at
most 400 lines, no module name used twice, no function longer than 60 lines, and the layers'
imports: a DAG in which each layer imports only the layers below it, core free of rclpy."""
import ast
import re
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


def test_no_module_is_longer_than_400_lines():
    long = {str(p.relative_to(PACKAGE)): n for p in MODULES
            if (n := len(p.read_text().splitlines())) > 400}
    assert not long, long


#: What each layer (a folder of the package) may import, itself included.
LAYERS = {
    'core': {'core'},
    'presentation': {'core', 'presentation'},
    'bag': {'core', 'bag'},
    'sweep': {'core', 'sweep'},
    'analysis': {'core', 'presentation', 'bag', 'analysis'},
    'nodes': {'core', 'presentation', 'bag', 'nodes'},
    'cli': {'core', 'presentation', 'bag', 'analysis', 'sweep', 'cli'},
    'runs': {'core', 'presentation', 'bag', 'analysis', 'cli', 'runs'},
}


def _module_name(path: Path, package: Path) -> str:
    parts = path.relative_to(package.parent).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def import_graph(package: Path = PACKAGE):
    """{module: the package's modules it imports} (at any depth of the file: a lazy import
    inside a function is an edge too; ``from pkg import mod`` is an edge to mod)."""
    paths = {_module_name(p, package): p for p in package.rglob('*.py')}
    graph = {}
    for name, path in paths.items():
        is_package = path.name == '__init__.py'
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ''
                if node.level:
                    here = name.split('.')[:len(name.split('.')) - (not is_package)]
                    here = here[:len(here) - (node.level - 1)]
                    base = '.'.join(here + ([base] if base else []))
                targets = [f'{base}.{a.name}' if f'{base}.{a.name}' in paths else base
                           for a in node.names]
            else:
                continue
            for target in targets:
                while target not in paths and '.' in target:
                    target = target.rsplit('.', 1)[0]
                if target in paths and target != name and target != package.name:
                    deps.add(target)
        graph[name] = deps
    return graph


def _layer(module: str) -> str:
    parts = module.split('.')
    return parts[1] if len(parts) > 1 else ''


def layer_violations(graph):
    return sorted(f'{m} imports {d}' for m, deps in graph.items() for d in deps
                  if _layer(m) in LAYERS and _layer(d) not in LAYERS[_layer(m)])


def cycles(graph):
    """Every strongly connected set of more than one module (Tarjan, iterative)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter[0]
                    counter[0] += 1
                    stack.append(child)
                    on.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                group = []
                while True:
                    member = stack.pop()
                    on.discard(member)
                    group.append(member)
                    if member == node:
                        break
                if len(group) > 1:
                    out.append(sorted(group))
    return out


def test_the_imports_form_a_dag_of_layers():
    graph = import_graph()
    assert set(_layer(m) for m in graph) - {''} <= set(LAYERS)     # every layer has a rule
    assert layer_violations(graph) == []
    assert cycles(graph) == []


def test_the_layer_check_finds_what_it_must(tmp_path):
    """A core module that imports a node, which imports back (a cycle of three, one edge
    relative, one inside a function)."""
    package = tmp_path / 'formation_control'
    for folder in ('core', 'nodes'):
        (package / folder).mkdir(parents=True)
        (package / folder / '__init__.py').write_text('')
    (package / '__init__.py').write_text('')
    (package / 'core' / 'a.py').write_text('from formation_control.core import b\n')
    (package / 'core' / 'b.py').write_text('def f():\n    from . import a\n'
                                           '    import formation_control.nodes.n\n')
    (package / 'nodes' / 'n.py').write_text('from ..core.a import x\n')
    graph = import_graph(package)
    assert graph['formation_control.nodes.n'] == {'formation_control.core.a'}
    assert layer_violations(graph) == ['formation_control.core.b imports '
                                       'formation_control.nodes.n']
    assert cycles(graph) == [['formation_control.core.a', 'formation_control.core.b',
                              'formation_control.nodes.n']]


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
    from formation_control.core.hot_path.compiled import HOT_PATH_SOURCES
    from formation_control.core.simulation.simulator import KERNEL_SOURCES
    for name in KERNEL_SOURCES + FILTER_SOURCES + HOT_PATH_SOURCES:
        assert (CORE_DIR / name).is_file(), name
    jitted = sorted(str(p.relative_to(CORE_DIR)) for p in CORE_DIR.rglob('*.py')
                    if ('@jitable' in p.read_text() or '@compiled_as' in p.read_text())
                    and p.name != '_jit.py')
    assert set(jitted) <= set(KERNEL_SOURCES) | set(HOT_PATH_SOURCES), jitted
    # a hot path inlines what it imports from core: each of those modules is in its list
    for path in (CORE_DIR / 'hot_path').glob('*.py'):
        imported = re.findall(r'from formation_control\.core\.([a-z_.]+) import', path.read_text())
        for module in imported:
            assert module.replace('.', '/') + '.py' in HOT_PATH_SOURCES, (path.name, module)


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


ROOT = PACKAGE.parent
#: Dotted names that are not modules: the keys of a bag's custom data.
NOT_MODULES = {'formation_control.scenario', 'formation_control.run',
               'formation_control.log_time'}
DOTTED = re.compile(r'\bformation_control(?:\.[A-Za-z_][A-Za-z0-9_]*)+')
#: ... and a module named from inside the package (``nodes.plumbing.cdr_readers``).
RELATIVE = re.compile(r'(?<![\w.])(?:core|nodes|analysis|bag|cli|runs|sweep|presentation)'
                      r'(?:\.[a-z_][a-z0-9_]*)+')
#: A repository path: a folder of the repository or the package, then a file of a kind the
#: repository holds (run outputs such as runs/sweep48 or bag/bag_0.mcap are not checked).
PATH = re.compile(r'(?<![\w/.-])((?:formation_control|core|nodes|analysis|bag|cli|runs|sweep|'
                  r'presentation|test|benchmarks|scripts|docs|config)/[\w/.-]*\.(?:py|md|sh|yaml))'
                  r'\b')


def _defined(path: Path):
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, (ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef)):
            names.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            names.update(n.id for t in targets for n in ast.walk(t) if isinstance(n, ast.Name))
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names.update((a.asname or a.name).split('.')[0] for a in node.names)
    return names


def dotted_name_exists(dotted: str, root: Path = ROOT) -> bool:
    """``formation_control.a.b[.attr]`` names a module of the package, or a name one
    defines (or imports)."""
    parts = dotted.split('.')
    for k in range(len(parts), 0, -1):
        base = root.joinpath(*parts[:k])
        path = base.with_suffix('.py')
        path = path if path.is_file() else base / '__init__.py'
        if path.is_file():
            return k == len(parts) or parts[k] in _defined(path)
    return False


def _words_of_python(text: str) -> str:
    """The docstrings and comments of a module: its prose."""
    import io
    import tokenize
    parts = [ast.get_docstring(node) or '' for node in ast.walk(ast.parse(text))
             if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef,
                                  ast.AsyncFunctionDef))]
    parts += [tok.string for tok in tokenize.generate_tokens(io.StringIO(text).readline)
              if tok.type == tokenize.COMMENT]
    return '\n'.join(parts)


def _prose():
    """(file, text, prose) of every page of docs/, the README, and every module, test,
    benchmark and script: the text is searched for formation_control.* names and paths, the
    prose (a module's docstrings and comments) for names given from inside the package."""
    files = (sorted((ROOT / 'docs').glob('*.md')) + [ROOT / 'README.md']
             + sorted(PACKAGE.rglob('*.py')) + sorted((ROOT / 'test').rglob('*.py'))
             + sorted((ROOT / 'benchmarks').glob('*.py')) + sorted((ROOT / 'scripts').glob('*')))
    here = Path(__file__).resolve()                 # its examples are stale on purpose
    out = []
    for f in files:
        if not f.is_file() or f.resolve() == here:
            continue
        text = f.read_text(errors='replace')
        out.append((f, text, _words_of_python(text) if f.suffix == '.py' else text))
    return out


def stale_names(prose):
    bad = set()
    for path, text, words in prose:
        where = path.relative_to(ROOT)
        for match in DOTTED.finditer(text):
            name = match.group(0).rstrip('.')
            if name not in NOT_MODULES and not dotted_name_exists(name):
                bad.add(f'{where}: {name}')
        for match in RELATIVE.finditer(words):
            name = match.group(0).rstrip('.')
            if not dotted_name_exists('formation_control.' + name):
                bad.add(f'{where}: {name}')
        for match in PATH.finditer(text):
            name = match.group(1)
            if not any((base / name).exists() for base in (ROOT, PACKAGE, ROOT / 'test')):
                bad.add(f'{where}: {name}')
    return sorted(bad)


def test_no_doc_or_docstring_names_a_module_or_path_that_does_not_exist():
    """Every ``formation_control.x.y`` and every repository path (``core/reference/goals.py``,
    ``test/system/test_netns.py``) in docs/, the README and the code's prose exists: a module
    that moved leaves no stale name behind."""
    assert stale_names(_prose()) == []


def test_the_stale_name_check_finds_what_it_must():
    text = ('see formation_control.bag.read_bag, '
            'formation_control.core.reference.goals.GoalPath and core/node_options.py, '
            'test/system/test_netns.py, runs/sweep48, formation_control.scenario, '
            'nodes.cdr and nodes.plumbing.cdr_readers')
    prose = [(ROOT / 'README.md', text, text)]
    assert stale_names(prose) == ['README.md: core/node_options.py',
                                  'README.md: formation_control.bag.read_bag',
                                  'README.md: nodes.cdr']
