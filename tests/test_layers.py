"""The layers of ../shared/ARCHITECTURE.md, checked over every import in bench/ (lazy ones too).

A module may import only from its own layer and the layers listed before it. The check reads the
source with ``ast``: an import inside a function or under ``TYPE_CHECKING`` counts like any other,
so a lazy back door (a device starting its simulated twin) fails it as well.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench"

#: bottom to top; each entry: the layer's name and the module prefixes it holds
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    (
        "ground",
        (
            "bench.errors",
            "bench.checks",
            "bench.bounds",
            "bench.files",
            "bench.tomlspec",
            "bench.shipped",
            "bench.project",
            "bench.logs",
        ),
    ),
    ("model", ("bench.model",)),
    ("vehicles", ("bench.vehicles",)),
    ("telemetry", ("bench.telemetry",)),
    ("devices", ("bench.devices",)),
    ("sim", ("bench.sim",)),
    ("rig", ("bench.connect",)),
    ("companion", ("bench.companion",)),
    ("trials", ("bench.trials",)),
    ("faces", ("bench.commands", "bench.cli", "bench.service", "bench.dashboards")),
)


def layer_of(module: str) -> int | None:
    """Index in LAYERS of the most specific prefix that holds ``module`` (None: in no layer)."""
    if module == "bench":  # the package's own face
        return 0
    best: tuple[int, int] | None = None  # (prefix length, layer)
    for i, (_name, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and (best is None or len(prefix) > best[0]):
                best = (len(prefix), i)
    return None if best is None else best[1]


def imported_modules(source: str, module: str) -> list[tuple[int, str]]:
    """(line, module) of every bench import in ``source`` (relative imports resolved against ``module``)."""
    out = []
    package = module.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            out.append((node.lineno, name))
    return [(line, name) for line, name in out if name == "bench" or name.startswith("bench.")]


def violations(sources: dict[str, str]) -> list[str]:
    """Every import that reaches up a layer, and every bench module that belongs to no layer."""
    found = []
    for module, source in sorted(sources.items()):
        own = layer_of(module)
        if own is None:
            found.append(f"{module}: in no layer of tests/test_layers.py")
            continue
        for line, target in imported_modules(source, module):
            other = layer_of(target)
            if other is not None and other > own:
                found.append(f"{module}:{line} imports {target} ({LAYERS[own][0]} -> {LAYERS[other][0]})")
    return found


def bench_sources() -> dict[str, str]:
    sources = {}
    for path in BENCH.rglob("*.py"):
        rel = path.relative_to(BENCH.parent).with_suffix("")
        parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
        sources[".".join(parts)] = path.read_text(encoding="utf-8")
    return sources


def test_no_layer_imports_a_higher_one() -> None:
    sources = bench_sources()
    assert len(sources) > 50  # the walk found the tree
    assert violations(sources) == []


@pytest.mark.parametrize(
    ("module", "source"),
    [
        ("bench.devices.stand.open", "def f():\n    from bench.sim.stand import start_sim_stand\n"),
        ("bench.devices.arms.open", "import bench.sim.dxl_bus\n"),
        ("bench.model.geometry", "from bench.telemetry import messages\n"),
        ("bench.sim.sitl", "from ..connect import open_vehicle\n"),
        ("bench.telemetry.recorder", "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import bench.trials\n"),
    ],
)
def test_the_check_fails_on_an_upward_import(module: str, source: str) -> None:
    found = violations({module: source})
    assert len(found) == 1 and f"{module}:" in found[0]


def test_the_check_allows_downward_and_sideways_imports() -> None:
    assert violations({"bench.connect": "from bench.sim.build import build_sim\nfrom bench.devices import uri\n"}) == []
    assert (
        violations({"bench.devices.stand.open": "from .hw import SerialStand\nfrom bench.errors import UserError\n"})
        == []
    )
    assert violations({"bench.nowhere": ""}) == ["bench.nowhere: in no layer of tests/test_layers.py"]
