"""Run every benchmark script in this folder (bench_*.py) and print their reports."""

import runpy
import sys
from pathlib import Path

here = Path(__file__).parent
for script in sorted(here.glob("bench_*.py")):
    if len(sys.argv) > 1 and not any(a in script.name for a in sys.argv[1:]):
        continue
    print(f"=== {script.name}", flush=True)
    runpy.run_path(str(script), run_name="__main__")
    print(flush=True)
