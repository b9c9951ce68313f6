"""The package's layers, checked from the imports (``ast``) so that they stay true.

Every ``stlctl`` module belongs to one layer (the table below). An import may only go to a module
of the same layer or of a lower rank: never upward, never sideways into a sibling layer of the
same rank (``learn`` and ``safety`` do not know each other, nor do ``spec`` and ``robots``), and no
import cycle anywhere. Imports inside functions (lazy imports) count like any other; imports under
``if TYPE_CHECKING:`` do not run and are not counted. ``docs/dev/architecture.md`` names the same
layers and modules; a test below keeps the two in step.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "stlctl"
DOC = ROOT / "docs" / "dev" / "architecture.md"

# layer -> rank: imports go to a lower rank or stay in their layer
RANKS = {"base": 0, "spec": 1, "robots": 1, "learn": 2, "safety": 2, "monitor": 2, "loop": 3, "api": 4,
         "cli": 5}
# module or package -> layer; a package covers its submodules. A new top-level module or package
# must be added here and to docs/dev/architecture.md.
LAYER_OF = {
    "stlctl": "base",            # the package root: __version__, and a lazy facade over the API
    "stlctl.errors": "base",
    "stlctl.atomic": "base",
    "stlctl.runlock": "base",
    "stlctl.settings": "base",
    "stlctl.resources": "base",
    "stlctl.presets": "base",
    "stlctl.spec": "spec",
    "stlctl.robots": "robots",
    "stlctl.learn": "learn",
    "stlctl.safety": "safety",
    "stlctl.traces": "monitor",
    "stlctl.monitor": "monitor",
    "stlctl.loop": "loop",
    "stlctl.runs": "loop",
    "stlctl.api": "api",
    "stlctl.gym": "api",
    "stlctl.export": "api",
    "stlctl.cli": "cli",
    "stlctl.__main__": "cli",
}
ROOT_NAMES_BELOW_API = {"__version__"}  # the root's other names import the API lazily


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(PKG.rglob("*.py"))}


def layer(mod: str) -> str | None:
    """The layer of ``mod``: its own entry, else that of the nearest package above it (not the root)."""
    parts = mod.split(".")
    for k in range(len(parts), 1, -1):
        if ".".join(parts[:k]) in LAYER_OF:
            return LAYER_OF[".".join(parts[:k])]
    return LAYER_OF.get(mod)


def _type_checking_only(node: ast.AST) -> bool:
    return isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)


def imports(path: Path) -> list[tuple[str, str | None, int]]:
    """``(module, name imported from the root or None, line)`` for every stlctl import that runs."""
    out: list[tuple[str, str | None, int]] = []

    def visit(node: ast.AST) -> None:
        if _type_checking_only(node):
            for child in node.orelse:  # the else branch runs
                visit(child)
            return
        if isinstance(node, ast.Import):
            out.extend((a.name, None, node.lineno) for a in node.names if a.name.split(".")[0] == "stlctl")
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path}:{node.lineno}: use absolute imports (from stlctl....)"
            base = node.module or ""
            if base.split(".")[0] == "stlctl":
                for a in node.names:  # `from stlctl.x import y` imports the module stlctl.x.y if there is one
                    sub = f"{base}.{a.name}"
                    if sub in MODULES:
                        out.append((sub, None, node.lineno))
                    else:
                        out.append((base, a.name if base == "stlctl" else None, node.lineno))
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(ast.parse(path.read_text(), str(path)))
    return out


GRAPH = {mod: imports(path) for mod, path in MODULES.items()}


def test_every_module_has_a_layer() -> None:
    missing = sorted(m for m in MODULES if layer(m) is None)
    assert not missing, (f"modules without a layer: {missing}. Add each (or its package) to LAYER_OF in "
                         f"tests/test_layers.py and to the layer table of docs/dev/architecture.md")
    stale = sorted(k for k in LAYER_OF if k not in MODULES)
    assert not stale, f"LAYER_OF names modules that no longer exist: {stale} (remove them here and in the doc)"
    assert set(LAYER_OF.values()) == set(RANKS)


def test_imports_go_down_or_stay_in_their_layer() -> None:
    bad = []
    for mod, deps in GRAPH.items():
        src = layer(mod)
        for dep, name, line in deps:
            if dep not in MODULES:
                bad.append(f"{MODULES[mod].relative_to(ROOT)}:{line}: imports {dep}, which is not a stlctl module")
                continue
            dst = layer(dep)
            if src is None or dst is None:  # reported by test_every_module_has_a_layer
                continue
            if dep == "stlctl" and RANKS[src] < RANKS["api"]:
                used = {name} if name else _root_attributes(MODULES[mod])
                if used - ROOT_NAMES_BELOW_API:
                    bad.append(f"{MODULES[mod].relative_to(ROOT)}:{line}: {src} reads stlctl.{sorted(used)} "
                               f"(the root's API names belong to the api layer; below it only __version__)")
                continue
            if src != dst and RANKS[dst] >= RANKS[src]:
                bad.append(f"{MODULES[mod].relative_to(ROOT)}:{line}: {mod} ({src}) imports {dep} ({dst})")
    assert not bad, "imports against the layers:\n" + "\n".join(sorted(set(bad)))


def _root_attributes(path: Path) -> set[str]:
    """Names read as ``stlctl.<name>`` in a module that does ``import stlctl``."""
    subs = {m.split(".")[1] for m in MODULES if m.count(".") >= 1}
    return {n.attr for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.Attribute)
            and isinstance(n.value, ast.Name) and n.value.id == "stlctl" and n.attr not in subs}


def test_no_import_cycle() -> None:
    edges = {m: sorted({d for d, _, _ in deps if d != m}) for m, deps in GRAPH.items()}
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def walk(m: str) -> list[str] | None:
        state[m] = 1
        path.append(m)
        for d in edges.get(m, ()):
            if state.get(d) == 1:
                return path[path.index(d):] + [d]
            if d not in state and (cycle := walk(d)):
                return cycle
        state[m] = 2
        path.pop()
        return None

    for m in sorted(edges):
        if m not in state:
            cycle = walk(m)
            assert cycle is None, "import cycle: " + " -> ".join(cycle)


def _doc_table() -> dict[str, str]:
    """The doc's layer table: ``| rank | layer | modules |`` rows, modules as `stlctl/...` paths."""
    rows: dict[str, str] = {}
    for line in DOC.read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 3 and cells[0].isdigit():
            for p in re.findall(r"`(stlctl/[^`]*)`", cells[2]):
                rows[p] = cells[1].strip("* ")
    return rows


def _as_path(mod: str) -> str:
    p = PKG.parent / mod.replace(".", "/")
    if p.is_dir():
        return f"{mod.replace('.', '/')}/" if mod != "stlctl" else "stlctl/__init__.py"
    return f"{mod.replace('.', '/')}.py"


def test_the_architecture_doc_names_the_same_layers() -> None:
    want = {_as_path(m): lay for m, lay in LAYER_OF.items()}
    got = _doc_table()
    assert got == want, (f"docs/dev/architecture.md's layer table and LAYER_OF in tests/test_layers.py differ: "
                         f"only in the doc {sorted(set(got) - set(want))}, only in the test "
                         f"{sorted(set(want) - set(got))}, other layer "
                         f"{sorted(k for k in set(got) & set(want) if got[k] != want[k])}")
    text = DOC.read_text()
    for lay, rank in RANKS.items():
        row = rf"\|\s*{rank}\s*\|\s*\**{lay}\**\s*\|"
        assert re.search(row, text), f"the doc's table lacks layer {lay} (rank {rank})"


def test_the_paths_the_doc_names_exist() -> None:
    """Every file or folder the doc names in backticks (``spec/grammar.lark``, ``stlctl/cli/``) exists,
    relative to the repository or to ``stlctl/``: a move that forgets the doc fails here."""
    names = set(re.findall(r"`([\w.-]+(?:/[\w.-]+)*/?)`", DOC.read_text()))
    paths = {n for n in names if "/" in n and (n.endswith("/") or re.search(r"\.(py|lark|md|yaml)$", n))}
    assert paths, "the doc names no paths: has its format changed?"
    missing = sorted(p for p in paths if not (ROOT / p).exists() and not (PKG / p).exists())
    assert not missing, f"docs/dev/architecture.md names paths that do not exist: {missing}"


def test_no_module_over_300_lines() -> None:
    # Modules of 100-300 lines are the house rule (issue 9); a longer one is a sign it does two jobs.
    long = {str(p.relative_to(ROOT)): n for p in PKG.rglob("*.py")
            if (n := len(p.read_text().splitlines())) > 300}
    assert not long, f"split these modules (lines): {long}"
