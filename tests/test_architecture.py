"""The import graph of the product (``guidance_service.*`` and ``sil_vessel``), parsed with ``ast``.

Every import statement counts, at any depth (function-level and ``TYPE_CHECKING`` imports too).
A *package* is the first component under ``guidance_service`` (``bus``, ``wire``, ``tracks``, or a
top-level module such as ``frames``); ``sil_vessel`` is one package. The product must have

(a) no cycle between packages;
(b) no import of a private (underscore) name from another module, and no import of a private
    module from outside the package that holds it (``planners`` may import ``planners._nf_kernels``,
    taking only public names from it);
(c) no import of ``sil_vessel`` from ``guidance_service``.

The checker itself is exercised on small synthetic sources first.
"""

from __future__ import annotations

import ast
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PRODUCT = ("guidance_service", "sil_vessel")

#: production imports of private names allowed (none)
KNOWN_PRIVATE_IMPORTS: frozenset[tuple[str, str, str]] = frozenset()


@dataclass(frozen=True, slots=True)
class Import:
    """One imported module (absolute name) and the names taken from it (empty for ``import m``)."""

    importer: str
    module: str
    names: tuple[str, ...]
    line: int


# --------------------------------------------------------------------------- the checker


def _resolve(importer: str, is_package: bool, module: str | None, level: int) -> str:
    if level == 0:
        return module or ""
    base = importer.split(".") if is_package else importer.split(".")[:-1]
    base = base[: len(base) - (level - 1)]
    return ".".join([*base, module] if module else base)


def imports_of(importer: str, source: str, is_package: bool = False) -> list[Import]:
    """Every import in ``source`` (module ``importer``), relative ones made absolute."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out.extend(Import(importer, a.name, (), node.lineno) for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            mod = _resolve(importer, is_package, node.module, node.level)
            out.append(Import(importer, mod, tuple(a.name for a in node.names), node.lineno))
    return out


def package_of(module: str) -> str | None:
    """The package of a product module (``guidance_service.bus.keys`` -> ``bus``), else None."""
    parts = module.split(".")
    if parts[0] == "sil_vessel":
        return "sil_vessel"
    if parts[0] != "guidance_service" or len(parts) < 2:
        return None
    return parts[1]


def targets(imp: Import, known: set[str]) -> list[str]:
    """Modules an import loads: ``from guidance_service import frames`` loads ``guidance_service.frames``."""
    subs = [f"{imp.module}.{n}" for n in imp.names if f"{imp.module}.{n}" in known]
    return subs if subs and imp.module == "guidance_service" else [imp.module, *subs]


def package_graph(imports: Mapping[str, list[Import]]) -> dict[str, set[str]]:
    """Package -> packages it imports (self-edges dropped)."""
    graph: dict[str, set[str]] = {}
    known = set(imports)
    for importer, imps in imports.items():
        src = package_of(importer)
        if src is None:
            continue
        graph.setdefault(src, set())
        for imp in imps:
            for target in targets(imp, known):
                dst = package_of(target)
                if dst is not None and dst != src:
                    graph[src].add(dst)
    return graph


def find_cycle(graph: Mapping[str, set[str]]) -> list[str] | None:
    """One cycle ``[a, b, ..., a]`` of ``graph``, or None (iterative depth-first search)."""
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    for start in sorted(graph):
        if state.get(start):
            continue
        stack = [(start, iter(sorted(graph.get(start, ()))))]
        path = [start]
        state[start] = 1
        while stack:
            node, children = stack[-1]
            child = next(children, None)
            if child is None:
                state[node] = 2
                stack.pop()
                path.pop()
            elif state.get(child) == 1:
                return [*path[path.index(child) :], child]
            elif not state.get(child):
                state[child] = 1
                path.append(child)
                stack.append((child, iter(sorted(graph.get(child, ())))))
    return None


def _private_module_owner(module: str) -> str | None:
    """The package holding the first private component of ``module`` (``a.b._c.d`` -> ``a.b``)."""
    parts = module.split(".")
    for i, part in enumerate(parts):
        if part.startswith("_") and not part.startswith("__"):
            return ".".join(parts[:i])
    return None


def _in_package(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def private_imports(imports: Mapping[str, list[Import]]) -> list[tuple[str, str, str]]:
    """``(importer, module, name)`` of every private name taken from another module, and
    ``(importer, module, "")`` of every private module imported from outside its package."""
    known = set(imports)
    bad = []
    for importer, imps in imports.items():
        for imp in imps:
            if package_of(imp.module) is None:
                continue  # third-party (e.g. protobuf's generated code) is not ours to judge
            owner = _private_module_owner(imp.module)
            if owner is not None and not _in_package(importer, owner):
                bad.append((importer, imp.module, ""))
            for name in imp.names:
                if not _private(name):
                    continue
                if f"{imp.module}.{name}" in known:  # a private module of package imp.module
                    if not _in_package(importer, imp.module):
                        bad.append((importer, imp.module, name))
                else:
                    bad.append((importer, imp.module, name))
    return bad


def simulator_imports(imports: Mapping[str, list[Import]]) -> list[Import]:
    """Imports of ``sil_vessel`` by ``guidance_service`` modules."""
    return [
        imp
        for importer, imps in imports.items()
        if importer.split(".")[0] == "guidance_service"
        for imp in imps
        if imp.module.split(".")[0] == "sil_vessel"
    ]


def product_imports(root: Path = ROOT) -> dict[str, list[Import]]:
    """Module name -> its imports, for every ``.py`` file of the product packages."""
    out = {}
    for top in PRODUCT:
        for path in sorted((root / top).rglob("*.py")):
            rel = path.relative_to(root).with_suffix("")
            is_package = rel.name == "__init__"
            parts = rel.parts[:-1] if is_package else rel.parts
            name = ".".join(parts)
            out[name] = imports_of(name, path.read_text(encoding="utf-8"), is_package)
    return out


def _synthetic(sources: Mapping[str, str]) -> dict[str, list[Import]]:
    return {m: imports_of(m, src, m.endswith("__init__")) for m, src in sources.items()}


# --------------------------------------------------------------------------- the checker, checked


def test_checker_finds_a_package_cycle_through_a_function_level_import():
    imps = _synthetic(
        {
            "guidance_service.bus.keys": "from guidance_service.wire.codec import x\n",
            "guidance_service.wire.codec": "def f():\n    from guidance_service.tracks import table\n",
            "guidance_service.tracks.table": "import guidance_service.bus.keys\n",
            "guidance_service.frames": "import math\n",
        }
    )
    graph = package_graph(imps)
    assert graph == {"bus": {"wire"}, "wire": {"tracks"}, "tracks": {"bus"}, "frames": set()}
    cycle = find_cycle(graph)
    assert cycle is not None and cycle[0] == cycle[-1] and set(cycle) == {"bus", "wire", "tracks"}
    graph["tracks"] = set()  # break it
    assert find_cycle(graph) is None


def test_checker_resolves_relative_imports_and_root_package_imports():
    imps = _synthetic(
        {
            "guidance_service.wire.codec": (
                "from ..tracks.report import TrackReport\nfrom . import track_pb2\n"
            ),
            "guidance_service.wire.track_pb2": "",
            "guidance_service.tracks.report": "from guidance_service import frames\n",
            "guidance_service.frames": "",
        }
    )
    assert package_graph(imps) == {"wire": {"tracks"}, "tracks": {"frames"}, "frames": set()}
    assert imps["guidance_service.wire.codec"][0].module == "guidance_service.tracks.report"
    assert imps["guidance_service.wire.codec"][1].module == "guidance_service.wire"


def test_checker_finds_private_names_and_private_modules_but_allows_a_package_its_own():
    imps = _synthetic(
        {
            "guidance_service.paths.path": "from guidance_service.paths.optimal import _segment, solve\n",
            "guidance_service.planners.nf": (
                "from guidance_service.planners import _kernels as k\n"
                "from guidance_service.planners._kernels import step\n"
            ),
            "guidance_service.sim.run": (
                "def f():\n    from guidance_service.planners._kernels import step\n"
                "from guidance_service.planners import _kernels\n"
            ),
            "guidance_service.planners._kernels": "from guidance_service.planners._math import fma as _fma\n",
            "guidance_service.planners._math": "",
            "guidance_service.wire.track_pb2": "from google.protobuf import _private as _p\n",
        }
    )
    assert sorted(private_imports(imps)) == [
        ("guidance_service.paths.path", "guidance_service.paths.optimal", "_segment"),
        ("guidance_service.sim.run", "guidance_service.planners", "_kernels"),
        ("guidance_service.sim.run", "guidance_service.planners._kernels", ""),
    ]


def test_checker_finds_the_simulator_imported_by_the_product():
    imps = _synthetic(
        {
            "guidance_service.demo": "def main():\n    import sil_vessel.main\n",
            "sil_vessel.core": "from guidance_service.models.cse1 import CSE1_MODEL\n",
        }
    )
    assert [(i.importer, i.module) for i in simulator_imports(imps)] == [
        ("guidance_service.demo", "sil_vessel.main")
    ]


# --------------------------------------------------------------------------- the product


@pytest.fixture(scope="module")
def product() -> dict[str, list[Import]]:
    imps = product_imports()
    assert "guidance_service.daemon.main" in imps and "sil_vessel.main" in imps
    return imps


def test_the_product_packages_have_no_import_cycle(product):
    graph = package_graph(product)
    assert {"bus", "wire", "tracks", "mavlink", "daemon", "sil_vessel"} <= set(graph)
    assert find_cycle(graph) is None, f"package import cycle: {' -> '.join(find_cycle(graph) or [])}"


def test_the_edge_packages_import_in_one_direction(product):
    graph = package_graph(product)
    assert "daemon" not in graph["mavlink"], "the MAVLink package must not import the daemon"
    assert not graph["wire"] & {"bus", "daemon", "mavlink"}, graph["wire"]
    assert not graph["tracks"] & {"bus", "wire", "daemon", "mavlink"}, graph["tracks"]
    wire_tracks = {
        imp.module
        for m, imps in product.items()
        if package_of(m) == "wire"
        for imp in imps
        if package_of(imp.module) == "tracks"
    }
    assert wire_tracks <= {"guidance_service.tracks.report"}, "wire may use the report type, not the table"


def test_no_production_import_of_a_private_name(product):
    found = set(private_imports(product))
    stale = KNOWN_PRIVATE_IMPORTS - found
    assert not stale, f"allow-listed private imports no longer present (drop them): {sorted(stale)}"
    assert sorted(found - KNOWN_PRIVATE_IMPORTS) == []


def test_the_product_never_imports_the_simulator(product):
    assert [f"{i.importer}:{i.line} imports {i.module}" for i in simulator_imports(product)] == []
