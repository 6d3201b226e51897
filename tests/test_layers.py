"""The package's layers import only downwards, and no module imports itself round a circle.

Every import in every module of ``python/grains`` (at the top or inside a function) is read
from its source; each module has a layer, and an import of a module of a higher layer fails.
"""

from __future__ import annotations

import ast
from pathlib import Path

import grains

PACKAGE = Path(grains.__file__).parent

#: Bottom to top. A module may import its own layer's and lower layers' modules.
LAYERS = [
    {"grains._grains", "grains._errors", "grains._version", "grains._threads", "grains._lock"},
    {"grains.gp", "grains.preprocess", "grains.probelog", "grains.stats", "grains.threshold"},
    {"grains.calibration"},
    {"grains.replay"},
    {"grains.testbed"},
    {"grains.rig", "grains.io"},
    {"grains.plots"},
    {"grains.experiments"},
    {"grains.demo"},
    {"grains.cli", "grains._cli_rig", "grains.__main__"},
]


def _unit(module: str) -> str:
    """The layer unit of a module: packages below the top (testbed, experiments) count as one."""
    parts = module.split(".")
    return ".".join(parts[:2])


def _layer(module: str) -> int:
    unit = _unit(module)
    for i, layer in enumerate(LAYERS):
        if unit in layer:
            return i
    raise AssertionError(f"{module} has no layer: add it to LAYERS")


def _modules() -> dict[str, Path]:
    out = {}
    for p in PACKAGE.rglob("*.py"):
        rel = p.relative_to(PACKAGE.parent).with_suffix("")
        name = ".".join(rel.parts)
        out[name.removesuffix(".__init__")] = p
    out["grains._grains"] = PACKAGE / "_grains.pyi"  # the extension (its stub): imports nothing
    return out


def _resolve(name: str, mods: dict[str, Path]) -> str:
    """The module ``name`` refers to: itself, or its longest prefix that is a module
    (``grains.x.name`` imported with ``from grains.x import name``)."""
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        if ".".join(parts[:k]) in mods:
            return ".".join(parts[:k])
    return name


def _imports(path: Path, mods: dict[str, Path]) -> set[str]:
    """Every grains module ``path`` imports (``"grains"``: the facade itself)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {_resolve(a.name, mods) for a in node.names if a.name.split(".")[0] == "grains"}
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "grains":
            if node.module == "grains":
                found |= {_resolve(f"grains.{a.name}", mods) for a in node.names}
            else:
                found.add(_resolve(node.module, mods))
    return found


def test_every_module_imports_only_downwards():
    mods = _modules()
    bad = []
    for name, path in mods.items():
        if name in ("grains", "grains._grains"):
            continue  # the facade re-exports the layers; the extension imports nothing
        for imp in _imports(path, mods):
            if imp == "grains":
                # The facade imports the lower layers; only the top (the command line) uses it.
                if _layer(name) < len(LAYERS) - 1:
                    bad.append(f"{name} imports the facade `grains` (import the module it needs)")
                continue
            if _layer(imp) > _layer(name):
                bad.append(f"{name} (layer {_layer(name)}) imports {imp} (layer {_layer(imp)})")
    assert not bad, "\n".join(sorted(bad))


def test_no_import_circle_between_units():
    mods = _modules()
    graph: dict[str, set[str]] = {}
    for name, path in mods.items():
        if name in ("grains", "grains._grains"):
            continue
        for imp in _imports(path, mods):
            if imp != "grains" and _unit(imp) != _unit(name):
                graph.setdefault(_unit(name), set()).add(_unit(imp))
    seen: dict[str, int] = {}

    def visit(u: str, stack: list[str]) -> None:
        seen[u] = 1
        for v in graph.get(u, ()):
            assert seen.get(v) != 1, "import circle: " + " -> ".join([*stack, u, v])
            if v not in seen:
                visit(v, [*stack, u])
        seen[u] = 2

    for u in graph:
        if u not in seen:
            visit(u, [])


def test_the_checker_sees_an_upward_import(tmp_path):
    """The check above can fail: a module of the lowest layers importing the experiments is caught."""
    bad = tmp_path / "m.py"
    bad.write_text("def f():\n    from grains.experiments import run_trial\n")
    assert "grains.experiments" in _imports(bad, _modules())
    assert _layer("grains.experiments.trial") > _layer("grains.probelog")
