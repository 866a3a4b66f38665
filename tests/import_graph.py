"""The package's import graph from its own source (AST), the layer table, and the checks on both.

Every ``import`` and ``from ... import`` under ``src/pru_upr`` counts: at module level, inside
functions and methods, and under ``if TYPE_CHECKING:``. ``python tests/import_graph.py`` prints
the module table of ``docs/architecture.md`` (layer, the package modules each imports);
``python tests/import_graph.py --write`` puts it there.
"""

from __future__ import annotations

import ast
import sys
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"

#: The layers, bottom first. A module belongs to the layer of the longest prefix listed here.
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    (
        "base",
        (
            "pru_upr.errors", "pru_upr.topology", "pru_upr.options", "pru_upr.parameters", "pru_upr.drives",
            "pru_upr._extras", "pru_upr._jitcache", "pru_upr._meshes", "pru_upr.threads", "pru_upr.summary",
            # a parameter set's build errors, and the closed form its assembly check needs (on jets)
            "pru_upr.build", "pru_upr._built", "pru_upr._jets",
            "pru_upr.budget", "pru_upr.inertial_parameters", "pru_upr.column_csv",
        ),
    ),
    (
        "kinematics",
        (
            "pru_upr.kinematics", "pru_upr._tree_kernel", "pru_upr.trajectory", "pru_upr.results",
            "pru_upr.description",
        ),
    ),
    (
        "solvers",
        (
            "pru_upr.screw", "pru_upr.pinocchio", "pru_upr.mjcf", "pru_upr._rk4", "pru_upr.mechanism",
            "pru_upr.sampled",
        ),
    ),
    (
        "analysis",
        (
            "pru_upr.sizing", "pru_upr.planning", "pru_upr.control", "pru_upr.identification",
            "pru_upr.manipulability", "pru_upr.dme_indices", "pru_upr.design", "pru_upr.calibration",
            "pru_upr.compare",
        ),
    ),
    ("facade", ("pru_upr.robot", "pru_upr.robot_analyses", "pru_upr")),
    ("presentation", ("pru_upr.reports", "pru_upr.plots", "pru_upr.viewer", "pru_upr.cli", "pru_upr._meshcat_server")),
)  # fmt: skip
LAYER_NAMES = tuple(name for name, _ in LAYERS)

#: The one allowed upward import: a result's ``figure()`` method (and ``page()``, its interactive
#: HTML twin) may import the plots at call time.
FIGURE_EXCEPTION = {("figure", "pru_upr.plots"), ("page", "pru_upr.plots")}


@dataclass(frozen=True)
class Edge:
    """One import of a package module by another.

    Attributes:
        source: The importing module (dotted name).
        target: The imported module (a submodule when the name imported is one, else the package).
        names: The names imported from it (empty for ``import x``).
        line: Line number in the source.
        function: The innermost function the import is in ("" at module level).
        type_only: Under ``if TYPE_CHECKING:``.
    """

    source: str
    target: str
    names: tuple[str, ...]
    line: int
    function: str
    type_only: bool


def modules() -> dict[str, Path]:
    """Every module of the package: dotted name -> file (a package is its ``__init__.py``)."""
    out = {}
    for path in sorted((SRC / "pru_upr").rglob("*.py")):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def layer_of(module: str) -> int:
    """Index in :data:`LAYERS` of a module (longest listed prefix); KeyError if none."""
    best, best_len = -1, -1
    for k, (_, prefixes) in enumerate(LAYERS):
        for p in prefixes:
            if (module == p or module.startswith(p + ".")) and len(p) > best_len:
                best, best_len = k, len(p)
    if best < 0:
        raise KeyError(module)
    return best


class _Visitor(ast.NodeVisitor):
    def __init__(self, module: str, is_package: bool, known: dict[str, Path]) -> None:
        self.module, self.is_package, self.known = module, is_package, known
        self.stack: list[str] = []
        self.type_only = 0
        self.edges: list[Edge] = []
        self.private: list[tuple[str, str, int]] = []  # (target module, name, line)
        self.aliases: dict[str, str] = {}  # local name -> package module

    def _base(self, node: ast.ImportFrom) -> str:
        if node.level == 0:
            return node.module or ""
        parts = self.module.split(".")
        if not self.is_package:
            parts = parts[:-1]
        parts = parts[: len(parts) - (node.level - 1)]
        return ".".join(parts + ([node.module] if node.module else []))

    def _add(self, target: str, names: tuple[str, ...], line: int) -> None:
        fn = self.stack[-1] if self.stack else ""
        self.edges.append(Edge(self.module, target, names, line, fn, self.type_only > 0))

    def visit_FunctionDef(self, node: ast.FunctionDef | ast.AsyncFunctionDef) -> None:
        self.stack.append(node.name)
        self.generic_visit(node)
        self.stack.pop()

    visit_AsyncFunctionDef = visit_FunctionDef

    def visit_If(self, node: ast.If) -> None:
        test = node.test
        tc = (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
            isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
        )
        self.type_only += tc
        for child in node.body:
            self.visit(child)
        self.type_only -= tc
        for child in node.orelse:
            self.visit(child)
        self.visit(node.test)

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            if alias.name == "pru_upr" or alias.name.startswith("pru_upr."):
                self._add(alias.name, (), node.lineno)
                if alias.asname:
                    self.aliases[alias.asname] = alias.name

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        base = self._base(node)
        if not (base == "pru_upr" or base.startswith("pru_upr.")):
            return
        plain: list[str] = []
        for alias in node.names:
            sub = f"{base}.{alias.name}"
            if sub in self.known:
                self._add(sub, (), node.lineno)
                self.aliases[alias.asname or alias.name] = sub
            else:
                plain.append(alias.name)
                if alias.name.startswith("_") and not alias.name.startswith("__") and base != self.module:
                    self.private.append((base, alias.name, node.lineno))
        if plain:
            self._add(base, tuple(plain), node.lineno)

    def visit_Attribute(self, node: ast.Attribute) -> None:
        if isinstance(node.value, ast.Name) and node.value.id in self.aliases:
            target = self.aliases[node.value.id]
            name = node.attr
            if (
                name.startswith("_")
                and not name.startswith("__")
                and target != self.module
                and f"{target}.{name}" not in self.known
            ):
                self.private.append((target, name, node.lineno))
        self.generic_visit(node)


@dataclass(frozen=True)
class Graph:
    """The scan: every edge, and every use of another module's underscore name."""

    modules: dict[str, Path]
    edges: tuple[Edge, ...]
    private: tuple[tuple[str, str, str, int], ...]  # (source, target, name, line)


def scan() -> Graph:
    """Scan every module under ``src/pru_upr``."""
    known = modules()
    edges: list[Edge] = []
    private: list[tuple[str, str, str, int]] = []
    for name, path in known.items():
        v = _Visitor(name, path.name == "__init__.py", known)
        v.visit(ast.parse(path.read_text(encoding="utf-8"), filename=str(path)))
        edges += [e for e in v.edges if e.target != name]
        private += [(name, t, n, line) for t, n, line in v.private]
    return Graph(known, tuple(edges), tuple(private))


def upward(graph: Graph) -> list[Edge]:
    """Edges that import a higher layer (the figure exception aside)."""
    out = []
    for e in graph.edges:
        if layer_of(e.target) > layer_of(e.source) and (e.function, e.target) not in FIGURE_EXCEPTION:
            out.append(e)
    return out


def cycles(graph: Graph) -> list[list[str]]:
    """The import cycles at run time: strongly connected components of more than one module (Tarjan).

    Imports under ``TYPE_CHECKING`` (never executed) and the figure exception do not count.
    """
    succ: dict[str, set[str]] = defaultdict(set)
    for e in graph.edges:
        if not e.type_only and (e.function, e.target) not in FIGURE_EXCEPTION:
            succ[e.source].add(e.target)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]
    sys.setrecursionlimit(max(10_000, sys.getrecursionlimit()))

    def strong(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(succ[v]):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph.modules):
        if v not in index:
            strong(v)
    return out


def table(graph: Graph) -> str:
    """The Markdown module table of ``docs/architecture.md``: layer by layer, every module."""
    deps: dict[str, set[str]] = defaultdict(set)
    for e in graph.edges:
        deps[e.source].add(e.target)
    lines = ["| layer | module | imports (package modules; at call time and for types included) |", "|---|---|---|"]
    for k, layer in enumerate(LAYER_NAMES):
        for name in sorted(m for m in graph.modules if layer_of(m) == k):
            imported = ", ".join(f"`{d.removeprefix('pru_upr.')}`" for d in sorted(deps[name])) or "nothing"
            lines.append(f"| {layer} | `{name}` | {imported} |")
    return "\n".join(lines)


#: The document whose last section is the table.
DOC = SRC.parent / "docs" / "architecture.md"
TABLE_START = "| layer | module |"


def write_doc() -> None:
    """Replace the table at the end of ``docs/architecture.md`` with the current one."""
    text = DOC.read_text(encoding="utf-8")
    DOC.write_text(text[: text.index(TABLE_START)] + table(scan()) + "\n", encoding="utf-8")


if __name__ == "__main__":
    if "--write" in sys.argv[1:]:
        write_doc()
    else:
        print(table(scan()))
