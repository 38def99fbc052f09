"""The package layers of docs/architecture.md hold in the code: each package imports only what its
row of the table allows, the simulator is a leaf, and no two modules import each other (directly
or round a longer cycle, lazy imports inside functions included)."""
from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / 'src'
ARCHITECTURE = ROOT / 'docs' / 'architecture.md'
PACKAGES = sorted(p.name for p in SRC.iterdir() if (p / 'package.xml').is_file())


def layer_table(text: str) -> dict[str, set[str]]:
    """package → the project packages it may import, from the table between the layer markers."""
    block = text.split('<!-- layers:begin -->', 1)[1].split('<!-- layers:end -->', 1)[0]
    table: dict[str, set[str]] = {}
    for line in block.splitlines():
        cells = [c.strip() for c in line.strip().strip('|').split('|')]
        if len(cells) != 3 or not cells[0].startswith('`'):
            continue
        table[cells[0].strip('`')] = set(re.findall(r'`([a-z_]+)`', cells[2]))
    return table


def module_name(path: Path) -> str:
    rel = path.relative_to(SRC).parts[1:]  # drop the ament package folder
    return '.'.join(Path(*rel).with_suffix('').parts).removesuffix('.__init__')


def imports_of(path: Path) -> set[str]:
    """Every module name this file imports, at module level or inside a function."""
    names: set[str] = set()
    package = module_name(path).rsplit('.', 1)[0] if path.name != '__init__.py' \
        else module_name(path)
    for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                parts = package.split('.')
                base = '.'.join(parts[:len(parts) - node.level + 1] + ([base] if base else []))
            names.add(base)
            names |= {f'{base}.{a.name}' for a in node.names}
    return names


def project_modules() -> dict[str, Path]:
    return {module_name(p): p for pkg in PACKAGES for p in (SRC / pkg / pkg).rglob('*.py')}


def layer_violations(table: dict[str, set[str]], imports: dict[str, set[str]]) -> list[str]:
    """'importer imports imported' for each import of a project package its row does not allow."""
    bad = []
    for module, names in sorted(imports.items()):
        own = module.split('.')[0]
        for name in sorted(names):
            top = name.split('.')[0]
            if top in table and top != own and top not in table.get(own, set()):
                bad.append(f'{module} imports {name}')
    return bad


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def module_graph() -> dict[str, set[str]]:
    modules = project_modules()
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        targets = set()
        for imported in imports_of(path):
            # 'from pkg import mod' names a module; 'from mod import func' names its module
            while imported and imported not in modules:
                imported = imported.rpartition('.')[0]
            if imported and imported != name and not name.startswith(imported + '.'):
                targets.add(imported)
        graph[name] = targets
    return graph


def test_the_table_names_every_package():
    assert set(layer_table(ARCHITECTURE.read_text())) == set(PACKAGES)


def test_every_package_imports_only_what_its_layer_allows():
    table = layer_table(ARCHITECTURE.read_text())
    imports = {name: imports_of(path) for name, path in project_modules().items()}
    assert layer_violations(table, imports) == []


def test_the_simulator_is_a_leaf():
    """collab_uav_sim imports nothing of the controllers, estimators, bridge, emulator or tools."""
    table = layer_table(ARCHITECTURE.read_text())
    assert table['collab_uav_sim'] == {'collab_uav_common'}
    setup = (SRC / 'collab_uav_sim' / 'setup.py').read_text()
    for other in ('collab_uav_control', 'collab_uav_estimation', 'ardrone_bridge',
                  'collab_uav_emulator', 'collab_uav_tools'):
        assert f"'{other}'" not in setup
    assert 'collab-uav =' not in setup, 'the console script lives in collab_uav_tools'


def test_no_two_modules_import_each_other():
    assert cycles(module_graph()) == []


def test_the_checks_catch_a_violation_and_a_cycle():
    """Negative controls: a forbidden import and a two-module cycle are both reported."""
    table = {'collab_uav_sim': {'collab_uav_common'}, 'collab_uav_control': set(),
             'collab_uav_common': set()}
    imports = {'collab_uav_sim.simulation': {'collab_uav_control.gains', 'numpy'}}
    assert layer_violations(table, imports) == [
        'collab_uav_sim.simulation imports collab_uav_control.gains']
    assert cycles({'a': {'b'}, 'b': {'c'}, 'c': {'a'}, 'd': {'a'}}) == [['a', 'b', 'c']]


def imported_modules_of(path: Path) -> set[str]:
    """The module each import statement of ``path`` names (``from M import x`` names M)."""
    names: set[str] = set()
    package = module_name(path) if path.name == '__init__.py' \
        else module_name(path).rsplit('.', 1)[0]
    for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                parts = package.split('.')
                base = '.'.join(parts[:len(parts) - node.level + 1] + ([base] if base else []))
            names.add(base)
    return names


def test_every_project_import_names_a_module_that_exists():
    """An import of a moved or misspelt module (a lazy one inside a function too) fails here,
    not in front of a user: every collab_uav_* / ardrone_bridge module named exists."""
    modules = project_modules()
    tops = {name.split('.')[0] for name in modules}
    missing = sorted(f'{m} imports {name}' for m, path in modules.items()
                     for name in imported_modules_of(path)
                     if name.split('.')[0] in tops and name not in modules)
    assert missing == []


def test_no_library_module_imports_a_command_module():
    """Commands (collab_uav_tools.commands.*) are leaves of the application: only the CLI
    dispatcher and other commands may import them."""
    bad = [f'{m} imports {t}' for m, targets in module_graph().items() for t in targets
           if t.startswith('collab_uav_tools.commands.')
           and not m.startswith(('collab_uav_tools.commands.', 'collab_uav_tools.cli'))]
    assert bad == []
