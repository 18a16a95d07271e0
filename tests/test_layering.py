"""The import graph points one way: ``mjswarm.cli → experiments → mjswarm.sim → controller
registry ← controllers → mjswarm.types``, with no cycle, not even one hidden by an import
inside a function (read from the sources with ``ast``; ``if TYPE_CHECKING:`` imports do not
run and are left out)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("mjswarm", "controllers", "experiments")
# mjswarm modules above experiments: the command line and the sweep benchmark it runs
ABOVE_EXPERIMENTS = {"mjswarm.cli", "mjswarm.sweep_bench", "mjswarm.bench"}
# what of the core a controller may see: plain data, its configuration, the registry
CONTROLLER_VIEW = {
    "mjswarm.types",
    "mjswarm.perceptions",
    "mjswarm.messages",
    "mjswarm.scenario",
    "mjswarm.scenario_world",
    "mjswarm.scenario_robots",
    "mjswarm.scenario_tasks",
    "mjswarm.scenario_behaviors",
    "mjswarm.config_schema",
    "mjswarm.controller_registry",
    "mjswarm.seeding",
    "mjswarm.grid",
}
SIMULATOR_ONLY = ("mujoco", "dm_control")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


def _resolve(name: str) -> str | None:
    """The first-party module ``name`` (a module, or a name inside one) is found in."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _imports(module: str) -> list[tuple[str, int, bool]]:
    """Every name ``module`` imports at run time: (imported module or name, line, inside a
    function)."""
    tree = ast.parse(MODULES[module].read_text())
    skipped = {
        id(n)
        for node in ast.walk(tree)
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)
        for n in ast.walk(node)
    }
    top = {id(n) for n in tree.body}
    for node in tree.body:  # a module-level try/if still imports at import time
        if isinstance(node, ast.Try | ast.If) and id(node) not in skipped:
            top |= {id(n) for n in ast.walk(node)}
    out = []
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        else:
            continue
        out += [(n, node.lineno, id(node) not in top) for n in names]
    return out


def _graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {m: set() for m in MODULES}
    for m in MODULES:
        for name, _, _ in _imports(m):
            target = _resolve(name) if name.split(".")[0] in PACKAGES else None
            if target is not None and target != m:
                graph[m].add(target)
    return graph


def _imported(module: str) -> set[str]:
    """The top-level names of everything ``module`` imports, first-party resolved to modules."""
    out = set()
    for name, _, _ in _imports(module):
        out.add(_resolve(name) if name.split(".")[0] in PACKAGES else name.split(".")[0])
    return out


def test_the_first_party_import_graph_has_no_cycle():
    graph = _graph()
    state: dict[str, int] = {}  # 1 on the current path, 2 done

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for t in sorted(graph[m]):
            assert state.get(t) != 1, "import cycle: " + " → ".join(path[path.index(t) :] + [t])
            if t not in state:
                visit(t, path + [t])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])


def test_the_core_imports_no_controller_and_experiments_only_from_the_command_line():
    for m in MODULES:
        if not m.startswith("mjswarm"):
            continue
        imported = _imported(m)
        assert not any(i.startswith("controllers") for i in imported), m
        if m not in ABOVE_EXPERIMENTS:
            assert not any(i.startswith("experiments") for i in imported), m


def test_controllers_see_only_plain_data_of_the_core_and_never_mujoco():
    for m in MODULES:
        if not m.startswith("controllers"):
            continue
        imported = _imported(m)
        core = {i for i in imported if i.startswith("mjswarm")}
        assert core <= CONTROLLER_VIEW, f"{m} imports {sorted(core - CONTROLLER_VIEW)}"
        assert not imported.intersection(SIMULATOR_ONLY), m


def test_experiments_never_import_the_command_line():
    for m in MODULES:
        if m.startswith("experiments"):
            imported = _imported(m)
            assert not imported.intersection(ABOVE_EXPERIMENTS), m
            assert "mjswarm.view.command" not in imported, m


def test_an_import_inside_a_function_says_why_it_is_lazy():
    """What is left inside functions is there for mujoco (MUJOCO_GL must be chosen first) or
    a heavy optional dependency, and says so (``lazy: …`` on its line or the one above)."""
    for m, path in MODULES.items():
        lines = path.read_text().splitlines()
        for name, line, inside in _imports(m):
            if inside and name.split(".")[0] in PACKAGES:
                said = " ".join(lines[max(0, line - 3) : line])
                assert "lazy:" in said, f"{m}:{line} imports {name}"
