"""What pyproject.toml declares is what bench/ imports: no missing dependency, no idle one."""

from __future__ import annotations

import ast
import re
import sys
import tomllib
from importlib.metadata import distribution, packages_distributions
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _declared(names: list[str]) -> set[str]:
    return {re.split(r"[<>=!~;\[ ]", n, maxsplit=1)[0].lower().replace("_", "-") for n in names}


#: developer tools inside the package, whose imports are dev extras (``make protos`` runs grpcio-tools)
DEV_TOOLS = {ROOT / "bench" / "telemetry" / "build_protos.py"}


#: optional extras that bench/ imports lazily (a missing one is a one-line message, never a traceback)
LAZY_EXTRAS = ("plots", "cluster", "parquet")


def _third_party_imports(folder: Path) -> set[str]:
    """Module names (to two components: ``google.protobuf``) imported anywhere under ``folder`` (lazy
    imports too), stdlib and ours left out."""
    names: set[str] = set()
    for path in set(folder.rglob("*.py")) - DEV_TOOLS:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names |= {".".join(a.name.split(".")[:2]) for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(".".join(node.module.split(".")[:2]))
    return {
        n
        for n in names
        if n.split(".")[0] not in sys.stdlib_module_names and n.split(".")[0] not in ("bench", "benchmarks", "tests")
    }


def _distributions(modules: set[str]) -> set[str]:
    """The distributions that provide ``modules``: for a namespace package several distributions share
    (``google``: protobuf, googleapis-common-protos ...), the one that holds the imported subpackage."""
    dists = packages_distributions()
    out: set[str] = set()
    for m in modules:
        top = m.split(".")[0]
        candidates = dists.get(top, [top])
        if len(candidates) > 1 and "." in m:
            folder = m.replace(".", "/") + "/"
            holding = [d for d in candidates if any(str(f).startswith(folder) for f in distribution(d).files or [])]
            candidates = holding or candidates
        out |= {d.lower().replace("_", "-") for d in candidates}
    return out


def test_core_dependencies_are_exactly_what_bench_imports() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extras = project["optional-dependencies"]
    declared = _declared(project["dependencies"])
    # these extras are part of what bench/ may import, each lazily and guarded by an ImportError:
    # the figures (plots), `bench sweep --ray` (cluster) and the sweep's Parquet table (parquet)
    for extra in LAZY_EXTRAS:
        declared |= _declared(extras[extra])
    imported = _distributions(_third_party_imports(ROOT / "bench"))
    assert imported - declared == set(), "imported by bench/ but not declared"
    assert declared - imported == set(), "declared but imported nowhere in bench/"


def test_lazy_extras_are_imported_only_inside_functions() -> None:
    """A module of bench/ imports an optional extra only in a function, so the CLI runs without it.

    matplotlib is the exception where a module is itself the figure (``plot.py``, ``figures.py``):
    those are imported only inside a try/except ImportError by their callers.
    """
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    lazy = {d for extra in LAZY_EXTRAS for d in _declared(project["optional-dependencies"][extra])}
    dists = packages_distributions()
    figure_modules = {"bench/trials/calibration/plot.py", "bench/trials/sweep/figures.py"}
    top_level = []
    for path in sorted(set((ROOT / "bench").rglob("*.py")) - DEV_TOOLS):
        rel = path.relative_to(ROOT).as_posix()
        for node in ast.parse(path.read_text(encoding="utf-8")).body:
            names = []
            if isinstance(node, ast.Import):
                names = [a.name.split(".")[0] for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module.split(".")[0]]
            for name in names:
                dist = {d.lower().replace("_", "-") for d in dists.get(name, [name])}
                if dist & lazy and not (rel in figure_modules and name == "matplotlib"):
                    top_level.append(f"{rel}:{node.lineno} imports {name}")
    assert top_level == []
