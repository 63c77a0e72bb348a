"""The house rules: thin commands that nothing imports, one-way imports, small modules."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from _support import REPO

SRC = REPO / "src" / "testbed"
COMMANDS = {f"testbed.{c}" for c in ("train", "evaluate", "report", "render", "map", "benchmark",
                                     "generate")}


def _module(path: Path) -> str:
    parts = path.relative_to(SRC.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, top_level_only: bool) -> set[str]:
    """testbed modules a file imports (at module level only, or anywhere), skipping the
    imports under ``if TYPE_CHECKING:``."""
    tree = ast.parse(path.read_text())
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    out = set()
    for node in nodes:
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("testbed"):
            out.add(node.module)
            out.update(f"{node.module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("testbed"))
    return out


MODULES = {_module(p): p for p in SRC.rglob("*.py")}


def test_no_module_imports_a_command() -> None:
    for name, path in MODULES.items():
        used = _imports(path, top_level_only=False) & COMMANDS
        assert not used - {name}, f"{name} imports the command {sorted(used)}"


def test_library_code_does_not_parse_arguments() -> None:
    """Only the commands use the CLI plumbing (argparse, exit statuses)."""
    for name, path in MODULES.items():
        if name in COMMANDS or name == "testbed._cli":
            continue
        text = path.read_text()
        assert "testbed._cli" not in _imports(path, top_level_only=False), name
        assert "import argparse" not in text, name


def test_module_level_imports_have_no_cycle() -> None:
    graph = {name: {m for m in _imports(path, top_level_only=True) if m in MODULES} - {name}
             for name, path in MODULES.items()}
    state: dict[str, int] = {}

    def visit(node: str, trail: list[str]) -> None:
        state[node] = 1
        for nxt in graph[node]:
            if state.get(nxt) == 1:
                raise AssertionError("import cycle: " + " -> ".join([*trail, node, nxt]))
            if nxt not in state:
                visit(nxt, [*trail, node])
        state[node] = 2

    for node in graph:
        if node not in state:
            visit(node, [])


@pytest.mark.parametrize("name", sorted(MODULES))
def test_modules_are_small(name: str) -> None:
    assert MODULES[name].read_text().count("\n") <= 400, name


# the names of the development machine's folder beside the checkout, built from parts so that
# this file, which looks for them, does not itself contain them
_BESIDE = (".." + "/" + "shared", "parent / " + '"' + "shared" + '"')


def test_nothing_reads_beside_the_repository() -> None:
    """Every file a test, script or benchmark needs is in the repository: no code names the
    development machine's folder beside the checkout (a user's clone has nothing beside it)."""
    offenders = []
    for top in ("src", "tests", "scripts", "bench", ".ci"):
        for path in (REPO / top).rglob("*"):
            if path.is_file() and path.suffix in (".py", ".sh", ".toml", ""):
                text = path.read_text(errors="ignore")
                if any(name in text for name in _BESIDE):
                    offenders.append(str(path.relative_to(REPO)))
    assert offenders == []
