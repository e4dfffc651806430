"""The package's shape in numbers: files and lines per folder, and the longest functions.

    python scripts/structure.py            # a table per folder of bench/, then the 15 longest functions
    python scripts/structure.py --top 30

Lines are physical lines of the ``.py`` files (generated code in ``bench/telemetry/gen`` left out);
a function's length runs from its ``def`` (decorators included) to its last line.
"""

from __future__ import annotations

import argparse
import ast
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "bench"
SKIP = ("bench/telemetry/gen",)


def sources() -> list[Path]:
    return sorted(
        p for p in PACKAGE.rglob("*.py") if not any(p.relative_to(ROOT).as_posix().startswith(s) for s in SKIP)
    )


def functions(path: Path) -> list[tuple[int, str]]:
    """(length in lines, qualified name) of every function and method in ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out: list[tuple[int, str]] = []

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                start = min([child.lineno, *(d.lineno for d in child.decorator_list)])
                out.append((child.end_lineno - start + 1, f"{prefix}{child.name}"))  # type: ignore[operator]
                visit(child, f"{prefix}{child.name}.")
            elif isinstance(child, ast.ClassDef):
                visit(child, f"{prefix}{child.name}.")

    visit(tree, "")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--top", type=int, default=15, help="how many of the longest functions to list")
    args = parser.parse_args()
    per_folder: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    longest: list[tuple[int, str]] = []
    for path in sources():
        rel = path.relative_to(ROOT)
        folder = rel.parent.as_posix()
        lines = len(path.read_text(encoding="utf-8").splitlines())
        per_folder[folder][0] += 1
        per_folder[folder][1] += lines
        longest += [(n, f"{rel.as_posix()}:{name}") for n, name in functions(path)]
    print(f"{'folder':36s} {'files':>5s} {'lines':>7s}")
    for folder in sorted(per_folder):
        files, lines = per_folder[folder]
        print(f"{folder:36s} {files:5d} {lines:7d}")
    total_files = sum(v[0] for v in per_folder.values())
    total_lines = sum(v[1] for v in per_folder.values())
    print(f"{'total':36s} {total_files:5d} {total_lines:7d}")
    print(f"\nthe {args.top} longest functions (lines):")
    for n, name in sorted(longest, reverse=True)[: args.top]:
        print(f"{n:5d}  {name}")


if __name__ == "__main__":
    main()
