"""The package's layout: packages in layers along the data flow, no import cycles (lazy
imports inside functions included), small modules and functions, distinct module names,
and one copy of the bundled data."""

from __future__ import annotations

import ast
import os
import sys
from pathlib import Path

import powervalve
from powervalve import resources

from .conftest import ROOT

PACKAGE = Path(powervalve.__file__).resolve().parent


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path) -> set[str]:
    """The powervalve modules a file imports at run time, anywhere in it (relative imports
    resolved; ``if TYPE_CHECKING:`` blocks are for the type checker only)."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = set()
    tree = ast.parse(path.read_text())
    typing_only = {id(n) for node in ast.walk(tree) if isinstance(node, ast.If) and ast.unparse(node.test) == "TYPE_CHECKING"
                   for n in ast.walk(node)}  # fmt: skip
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.startswith("powervalve"):
                out.add(mod)
                for alias in node.names:  # "from . import plan" imports a module
                    if (PACKAGE.parent / (mod + "." + alias.name).replace(".", os.sep)).with_suffix(
                        ".py"
                    ).exists() or (
                        PACKAGE.parent
                        / (mod + "." + alias.name).replace(".", os.sep)
                        / "__init__.py"
                    ).exists():
                        out.add(mod + "." + alias.name)
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("powervalve")}
    out.discard(name)
    return out


def test_no_import_cycles():
    graph = {_module_name(p): _imports(p) for p in PACKAGE.rglob("*.py")}
    # the package's own __init__ re-exports everything: it is the top, not a layer
    graph = {
        m: {d for d in deps if d != "powervalve"} for m, deps in graph.items() if m != "powervalve"
    }
    state: dict[str, int] = {}
    cycles = []

    def visit(m: str, stack: list[str]) -> None:
        state[m] = 1
        for d in sorted(graph.get(m, ())):
            if d not in graph:
                continue
            if state.get(d) == 1:
                cycles.append(stack[stack.index(d) :] + [d] if d in stack else [m, d])
            elif d not in state:
                visit(d, stack + [d])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert not cycles, cycles


#: The ladder: a module imports only from lower rungs (and its own package). valve and plan
#: share a rung and import neither each other. exceptions, extras and resources are leaves
#: that every layer may use (and version); the package's own __init__ re-exports, and is the top.
RUNGS = {"model": 1, "valve": 2, "plan": 2, "sim": 3, "apps": 4}
LEAVES = {
    "powervalve.exceptions",
    "powervalve.extras",
    "powervalve.resources",
    "powervalve.version",
}


def _layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_arrows_go_down_the_ladder_only():
    wrong = []
    for path in PACKAGE.rglob("*.py"):
        name = _module_name(path)
        if name == "powervalve":
            continue
        if name in LEAVES:
            deps = _imports(path) - {"powervalve"}
            wrong += [f"{name} -> {d}" for d in deps if d not in LEAVES]
            continue
        layer = _layer(name)
        assert layer in RUNGS, f"{name} lies outside the packages {sorted(RUNGS)}"
        for dep in _imports(path):
            if dep in LEAVES or _layer(dep) == layer:
                continue
            if dep == "powervalve" or RUNGS.get(_layer(dep), 99) >= RUNGS[layer]:
                wrong.append(f"{name} -> {dep}")
    assert not wrong, wrong


def test_every_package_says_what_it_owns():
    folders = {p.parent for p in PACKAGE.rglob("*.py")}
    assert not [f for f in folders if not (f / "__init__.py").exists()]  # no namespace package
    for init in PACKAGE.rglob("__init__.py"):
        doc = ast.get_docstring(ast.parse(init.read_text()))
        assert doc and len(doc) > 80, init


def test_modules_and_functions_stay_small():
    big, long = [], []
    for path in PACKAGE.rglob("*.py"):
        text = path.read_text()
        if text.count("\n") > 350:
            big.append(f"{path.name}: {text.count(chr(10))} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                body = node.body
                if isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                    body = body[1:]
                if body and body[-1].end_lineno - body[0].lineno + 1 > 50:  # type: ignore[operator]
                    long.append(f"{path.name}:{node.lineno} {node.name}")
    assert not big and not long, (big, long)


def test_module_names_are_distinct_and_shadow_no_standard_module():
    names = [p.stem for p in PACKAGE.rglob("*.py") if p.stem != "__init__"]
    assert len(names) == len(set(names)), sorted(n for n in names if names.count(n) > 1)
    assert not set(names) & set(sys.stdlib_module_names), set(names) & set(sys.stdlib_module_names)


def test_the_core_imports_no_extra():
    """Filtering needs only the core: importing powervalve loads no optional dependency."""
    import subprocess

    code = (
        "import sys, powervalve as pv; pv.PowerValve; "
        "print(' '.join(m for m in ('crocoddyl', 'mim_solvers', 'dask', 'matplotlib', 'meshcat', "
        "'mujoco', 'tqdm') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_the_planner_imports_none_of_pinocchios_other_visualizers():
    """crocoddyl's import takes MeshcatVisualizer alone (plan/backend.py): no trimesh (viser's
    visualizer); a later import of pinocchio.visualize is the whole package, with the class
    crocoddyl holds."""
    import subprocess

    code = (
        "import sys; from powervalve.plan.backend import crocoddyl; "
        "print('trimesh' in sys.modules, 'pinocchio.visualize' in sys.modules); "
        "import pinocchio.visualize as v; "
        "print(v.MeshcatVisualizer is crocoddyl.MeshcatVisualizer, hasattr(v, 'GepettoVisualizer'))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False", "True", "True"]


def test_an_import_that_needs_more_of_pinocchio_visualize_falls_back(tmp_path):
    """lean_import of a module that takes another visualizer from pinocchio.visualize (by
    attribute; a from-import fails as ImportError the same way) imports the whole package."""
    import subprocess

    (tmp_path / "needs_more.py").write_text(
        "import pinocchio.visualize as v\nG = v.GepettoVisualizer\n"
    )
    code = (
        f"import sys; sys.path.insert(0, {str(tmp_path)!r}); "
        "from powervalve.extras import lean_import; "
        "print(lean_import('needs_more').G.__name__)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["GepettoVisualizer"]


def test_bundled_data_is_one_copy():
    """The package's data are the repository's files (symbolic links), not copies."""
    for packaged, source in (
        (PACKAGE / "data" / "urdf" / "tower_crane.urdf", ROOT / "urdf" / "tower_crane.urdf"),
        (
            PACKAGE / "data" / "examples" / "tower_crane_paper.toml",
            ROOT / "examples" / "tower_crane_paper.toml",
        ),
    ):
        assert packaged.is_symlink() and packaged.resolve() == source.resolve()
    assert resources.bundled_urdf().resolve() == (ROOT / "urdf" / "tower_crane.urdf").resolve()
