"""List the compiled (numba) kernels of `tracktrav` that take more than N parameters (issue 21: at most 10).

    python bench/kernel_arguments.py [--most 10] [--src src]

Imports every module under ``src/tracktrav`` (those whose optional dependencies are missing are
skipped and named) and prints each numba dispatcher defined there with its parameter count.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import pkgutil
import sys
from pathlib import Path


def kernels(package: str = "tracktrav"):
    """(module, name, parameter count) of every numba dispatcher defined in the package."""
    import numba.core.registry

    root = importlib.import_module(package)
    seen, skipped = {}, []
    for info in pkgutil.walk_packages(root.__path__, package + "."):
        if info.name.endswith("__main__"):  # runs the CLI
            continue
        try:
            mod = importlib.import_module(info.name)
        except Exception as exc:  # optional extras (ROS 2, rasterio, ...)
            skipped.append(f"{info.name} ({exc.__class__.__name__})")
            continue
        for name, obj in vars(mod).items():
            if isinstance(obj, numba.core.registry.CPUDispatcher) and obj.py_func.__module__ == info.name:
                n = len(inspect.signature(obj.py_func).parameters)
                seen[(info.name, name)] = n
    return seen, skipped


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--most", type=int, default=10)
    ap.add_argument("--src", default=str(Path(__file__).resolve().parents[1] / "src"))
    args = ap.parse_args()
    sys.path.insert(0, args.src)
    seen, skipped = kernels()
    over = sorted(((n, m, k) for (m, k), n in seen.items() if n > args.most), reverse=True)
    print(f"{len(seen)} compiled kernels in {args.src}; {len(over)} take more than {args.most} parameters:")
    for n, m, k in over:
        print(f"  {n:3d}  {m}.{k}")
    if skipped:
        print("not imported: " + ", ".join(skipped))


if __name__ == "__main__":
    main()
