"""The package's rooms follow the data path: object model → physics → rig procedures → envs
→ labels → learners → experiments. Read from the source with ``ast``, nothing imported: no
import cycle between modules, no import from a room above, modules and folders a reader
can take in at one sitting, and every room says its job."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# pyproject's package-dir: installed name -> folder of the checkout.
PACKAGE_DIRS = {"softgrasp": "softgrasp", "softgrasp.envs": "envs", "softgrasp.agents": "agents",
                "softgrasp.experiments": "experiments"}
# (prefix, rank), most specific first: a module may import ranks at or below its own.
ROOMS = [
    ("softgrasp.registration", 0), ("softgrasp._gymnasium_hook", 0),
    ("softgrasp.envs.util", 0),
    ("softgrasp.envs.model", 1),
    ("softgrasp.envs.physics", 2),
    ("softgrasp.envs.rig", 3),
    ("softgrasp.envs.labels", 5),
    ("softgrasp.envs", 4),
    ("softgrasp.agents", 6),
    ("softgrasp.experiments", 7),
    ("softgrasp", 8),
]
MAX_LINES = 450
MAX_MODULES_PER_FOLDER = 12


def _modules() -> dict[str, Path]:
    mods: dict[str, Path] = {}
    for pkg, folder in PACKAGE_DIRS.items():
        base = ROOT / folder
        for path in base.rglob("*.py"):
            parts = list(path.relative_to(base).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            name = ".".join([pkg, *parts])
            if pkg == "softgrasp" and parts and (base / parts[0]).is_dir():
                continue
            mods[name] = path
    return mods


MODULES = _modules()


def _type_checking(node: ast.AST) -> bool:
    return isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)


def _imports(tree: ast.AST) -> set[str]:
    """The project's modules this tree imports, at any depth (a function's lazy import
    counts), except under ``if TYPE_CHECKING:``, which never runs."""
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        if _type_checking(node):
            return
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            subs = {f"{node.module}.{a.name}" for a in node.names} & MODULES.keys()
            # ``from pkg import submodule`` imports the submodule, not the package's names.
            found.update(subs or {node.module})
            if len(subs) < len(node.names):
                found.add(node.module)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return found & MODULES.keys()


GRAPH = {name: _imports(ast.parse(path.read_text())) - {name} for name, path in MODULES.items()}


def _rank(module: str) -> int:
    return next(rank for prefix, rank in ROOMS if module == prefix
                or module.startswith(prefix + "."))


def test_the_graph_sees_the_package():
    assert len(MODULES) > 80
    assert "softgrasp.envs.model.lattice" in GRAPH["softgrasp.envs.rig.trial"]


def test_no_import_cycle():
    cycles, state, path = [], {}, []

    def walk(u: str) -> None:
        state[u] = "open"
        path.append(u)
        for v in sorted(GRAPH[u]):
            if state.get(v) == "open":
                cycles.append(" -> ".join(path[path.index(v):] + [v]))
            elif v not in state:
                walk(v)
        path.pop()
        state[u] = "done"

    for m in sorted(GRAPH):
        if m not in state:
            walk(m)
    assert not cycles, cycles


def test_no_import_from_a_room_above():
    upward = [f"{a} -> {b}" for a, deps in GRAPH.items() for b in deps if _rank(b) > _rank(a)]
    assert not upward, upward


def test_the_env_room_needs_no_learner_library():
    """An env-only install has no torch, SB3, matplotlib or Ray: no module below the
    learners imports them at module level."""
    heavy = ("torch", "stable_baselines3", "matplotlib", "tensorboard", "ray", "rich")
    offenders = []
    for name, path in MODULES.items():
        if _rank(name) >= _rank("softgrasp.agents") or name.endswith("ray_jobs"):
            continue
        for node in ast.parse(path.read_text()).body:
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            offenders += [f"{name}: {n}" for n in names if n.split(".")[0] in heavy]
    assert not offenders, offenders


@pytest.mark.parametrize("folder", ["softgrasp", "envs", "agents", "experiments", "tests",
                                    "benchmarks"])
def test_modules_fit_one_sitting(folder):
    long = {str(p.relative_to(ROOT)): n for p in (ROOT / folder).rglob("*.py")
            if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, long


def test_folders_hold_a_dozen_modules():
    crowded = {}
    for folder in PACKAGE_DIRS.values():
        for d in [ROOT / folder, *(p for p in (ROOT / folder).rglob("*") if p.is_dir())]:
            n = len([p for p in d.glob("*.py") if p.name != "__init__.py"])
            if n > MAX_MODULES_PER_FOLDER:
                crowded[str(d.relative_to(ROOT))] = n
    assert not crowded, crowded


def test_every_room_says_its_job():
    for name, path in MODULES.items():
        if path.name == "__init__.py":
            doc = ast.get_docstring(ast.parse(path.read_text()))
            assert doc and len(doc.split()) >= 5, f"{name} has no docstring saying its job"


def test_every_package_folder_is_in_the_wheel():
    """pyproject.toml lists its packages by name: a new folder left out of the list imports
    from a checkout but not from an installed wheel."""
    tomllib = pytest.importorskip("tomllib")  # Python 3.11 on
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
                 ["packages"])
    found = {name for name, path in MODULES.items() if path.name == "__init__.py"}
    assert found <= listed, sorted(found - listed)
