"""`make bench`: run every benchmark module in turn; each writes its section of docs/performance.md."""

from __future__ import annotations

import importlib
import sys

MODULES = (
    "benchmarks.bench_morphology",
    "benchmarks.bench_recorder",
    "benchmarks.bench_sim",
    "benchmarks.bench_dxl",
    "benchmarks.bench_stand",
    "benchmarks.bench_replay",
    "benchmarks.bench_service",
)


def main() -> int:
    failed = []
    for name in MODULES:
        print(f"== {name}", flush=True)
        try:
            importlib.import_module(name).main()
        except ModuleNotFoundError as exc:
            if exc.name == name:
                print(f"   (not present yet: {name})")
                continue
            failed.append(name)
            print(f"   failed: {exc!r}")
        except Exception as exc:  # a failing benchmark should not hide the others
            failed.append(name)
            print(f"   failed: {exc!r}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
