"""Run every benchmark of bench/ in turn with its default arguments (`make bench`).

Each script prints its own figures (medians of several runs) and names the machine; nothing here
is a test. The validation of the quasi-static solver against physics is not included (it rewrites
docs/quasistatic-validation.*): run `python bench/validate_quasistatic.py` for it.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

SCRIPTS = ["bench_costs.py", "bench_assess.py", "bench_quasistatic.py", "bench_maps.py", "bench_learn.py",
           "bench_reconstruction.py", "bench_render.py", "bench_ros.py"]


def main() -> int:
    here = Path(__file__).resolve().parent
    failed = []
    for name in SCRIPTS:
        print(f"\n===== {name}", flush=True)
        if subprocess.run([sys.executable, str(here / name)]).returncode != 0:
            failed.append(name)
    if failed:
        print(f"\nfailed: {', '.join(failed)}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
