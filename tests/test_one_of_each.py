"""One of each, checked over the source: the simulated vehicle is assembled in one module, and the
payload's bounds are defined once (``bench/bounds.py``) and used by every layer that checks a payload.

The check reads every module of ``bench/`` with ``ast``, so a second assembly or a private copy of a
bound, however it is spelled, fails it.
"""

from __future__ import annotations

import ast
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "bench"
#: the classes only the simulated bench's builder may construct
ASSEMBLY = ("SimSpec", "SimVehicle", "MavlinkServer", "Sitl")
#: the modules that take a payload from a user (a flag, a spec file, a request, a connection string)
PAYLOAD_CHECKERS = (
    "bench.sim.build",  # bench sim, sim://, every trial's simulated bench
    "bench.trials.spec",  # trial specs
    "bench.trials.sweep.grid",  # sweep grids
    "bench.service.models",  # the service's requests
    "bench.commands.model_cmds",  # bench morphology, bench paper-grid
    "bench.model.morphology.result",  # the model's own functions
)
#: constants that name a payload but bound no input (module -> name, and why)
NOT_BOUNDS = {
    ("bench.model.estimation", "MIN_PAYLOAD_KG"): "the estimator's threshold below which a payload is not observable",
}


def modules() -> dict[str, ast.Module]:
    out = {}
    for path in sorted(BENCH.rglob("*.py")):
        rel = path.relative_to(BENCH.parent).with_suffix("")
        if "gen" in rel.parts:
            continue
        name = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
        out[name] = ast.parse(path.read_text(encoding="utf-8"))
    return out


def calls_to(tree: ast.AST, names: tuple[str, ...]) -> set[str]:
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else None
            if name in names:
                found.add(name)
    return found


def test_the_simulated_vehicle_is_assembled_in_one_module() -> None:
    where = {name: calls_to(tree, ASSEMBLY) for name, tree in modules().items()}
    assert {name for name, found in where.items() if found} == {"bench.sim.build"}
    assert where["bench.sim.build"] == set(ASSEMBLY)
    # and the old spelling of the spec is gone everywhere
    texts = [p.read_text(encoding="utf-8") for p in BENCH.rglob("*.py")]
    assert not any("SitlConfig" in text for text in texts)


def _numeric(value: ast.expr) -> bool:
    if isinstance(value, ast.Constant):
        return isinstance(value.value, int | float) and not isinstance(value.value, bool)
    if isinstance(value, ast.UnaryOp):
        return _numeric(value.operand)
    return False


def test_payload_bounds_are_defined_once_and_used_where_payloads_are_checked() -> None:
    trees = modules()
    defined = {}
    for name, tree in trees.items():
        for node in ast.walk(tree):
            targets = node.targets if isinstance(node, ast.Assign) else []
            for t in targets:
                bound = isinstance(t, ast.Name) and t.id.isupper() and any(w in t.id for w in ("PAYLOAD", "OFFSET"))
                if bound and (name, t.id) not in NOT_BOUNDS and _numeric(node.value):  # type: ignore[attr-defined]
                    defined.setdefault(name, []).append(t.id)
        if calls_to(tree, ("PayloadBounds",)) and name != "bench.bounds":
            defined.setdefault(name, []).append("PayloadBounds(...)")
    assert defined == {}, f"payload bounds defined outside bench/bounds.py: {defined}"
    for name in PAYLOAD_CHECKERS:
        imported = {
            node.module
            for node in ast.walk(trees[name])
            if isinstance(node, ast.ImportFrom) and node.module is not None
        }
        assert "bench.bounds" in imported, f"{name} checks payloads without bench.bounds"


def test_the_table_holds_both_rows() -> None:
    from bench.bounds import FLIGHT_PAYLOAD, MODEL_PAYLOAD

    assert (FLIGHT_PAYLOAD.mass_max_kg, FLIGHT_PAYLOAD.offset_max_m) == (3.0, 0.3)
    # the model's row lies beyond what any morphology carries (6.15 kg at the centre), the flight row inside
    assert MODEL_PAYLOAD.mass_max_kg > 6.15 > FLIGHT_PAYLOAD.mass_max_kg
