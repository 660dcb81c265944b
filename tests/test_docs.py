"""Every Python block of the README and of docs/*.md runs as written, in order, one
namespace per file (the README's blocks build on each other)."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import pytest

from .conftest import ROOT

DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)


def _blocks(path: Path) -> list[str]:
    return BLOCK.findall(path.read_text())


def test_the_readme_has_python_blocks():
    assert len(_blocks(ROOT / "README.md")) >= 4


@pytest.mark.parametrize("path", [p for p in DOCS if _blocks(p)], ids=lambda p: p.name)
def test_python_blocks_run(path: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    for folder in ("urdf", "examples"):  # the blocks' relative paths, from a scratch folder
        (tmp_path / folder).symlink_to(ROOT / folder)
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {"__name__": "__docs__"}
    for i, code in enumerate(_blocks(path)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a scenario's advisories are not the point here
            exec(compile(code, f"{path.name}, python block {i + 1}", "exec"), namespace)
