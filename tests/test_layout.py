"""The package's layout: no import cycles (lazy imports inside functions included), and
one copy of the bundled data."""

from __future__ import annotations

import ast
import os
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
