"""The black-box boundary: the planner, the models and the perception never import the
robot's side (the controller, the sensing, the station); they see the robot only through
the station's ports, whose types are in the contract module quadstep.interfaces."""

import ast
import pathlib

import quadstep

PACKAGE = pathlib.Path(quadstep.__file__).parent
WALLED_OFF = ("planning", "motion_models", "perception")
# The robot's side of the station's ports.
ROBOT_SIDE = ("quadstep.controller", "quadstep.sensing", "quadstep.station")


def _imported_modules(path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield node.module
            yield from (f"{node.module}.{alias.name}" for alias in node.names)


def _offenders(forbidden):
    offenders = []
    for package in WALLED_OFF:
        files = sorted((PACKAGE / package).rglob("*.py"))
        assert files, package
        for path in files:
            for module in _imported_modules(path):
                if any(module == name or module.startswith(name + ".") for name in forbidden):
                    offenders.append(f"{path.relative_to(PACKAGE)} imports {module}")
    return offenders


def test_planning_models_and_perception_never_import_the_controller():
    assert _offenders(("quadstep.controller",)) == []


def test_planning_models_and_perception_import_only_the_contract_of_the_robot_side():
    assert _offenders(ROBOT_SIDE) == []
    # The contract itself is what they import (the check sees it).
    assert _offenders(("quadstep.interfaces",))


def _module_name(path):
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _quadstep_imports(path, modules):
    """The quadstep modules that `path` imports anywhere in it (module level or inside a
    function): `from a import b` names the module a.b when there is one, else a."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                base = f"{anchor}.{base}" if base else anchor
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base
                       for alias in node.names]
        else:
            continue
        for target in targets:
            while target and target not in modules:  # `import a.b.c` where c is a name
                target = target.rpartition(".")[0]
            if target and target != name:
                yield target


def _import_cycles(graph):
    """One cycle (a list of modules, first == last) per strongly connected component."""
    index, low, stack, on_stack, components = {}, {}, [], set(), []

    def visit(node):
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for succ in sorted(graph[node]):
            if succ not in index:
                visit(succ)
                low[node] = min(low[node], low[succ])
            elif succ in on_stack:
                low[node] = min(low[node], index[succ])
        if low[node] == index[node]:
            component = set()
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.add(member)
                if member == node:
                    break
            if len(component) > 1:
                components.append(component)

    for node in sorted(graph):
        if node not in index:
            visit(node)
    cycles = []
    for component in components:
        start = min(component)
        paths = {start: [start]}
        frontier = [start]
        while frontier:  # breadth first, inside the component, back to `start`
            node = frontier.pop(0)
            if start in graph[node]:
                cycles.append(paths[node] + [start])
                break
            for succ in sorted(graph[node] & component):
                if succ not in paths:
                    paths[succ] = paths[node] + [succ]
                    frontier.append(succ)
    return cycles


def test_no_import_cycle_among_quadstep_modules():
    files = sorted(PACKAGE.rglob("*.py"))
    modules = {_module_name(path) for path in files}
    graph = {_module_name(path): set(_quadstep_imports(path, modules)) for path in files}
    assert graph["quadstep.perception"] >= {"quadstep.perception.grid"}  # the walk sees imports
    cycles = [" -> ".join(cycle) for cycle in _import_cycles(graph)]
    assert cycles == [], "import cycles:\n" + "\n".join(cycles)
