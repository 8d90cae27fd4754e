"""The package's layers are a contract (import-linter, ``[tool.importlinter]`` in pyproject.toml).

numerics -> model -> solvers | symbolic | plotting -> analysis -> beyond -> errata: each layer
imports only the layers below it, with no cycle, and no numerical layer imports plotting.  The
contract is checked on the package as it is, and on a copy with one upward import added, so
that the test can fail.
"""

import shutil
import subprocess
import sys
from pathlib import Path

import flapping_formations

ROOT = Path(__file__).resolve().parents[1]
PKG = Path(flapping_formations.__file__).resolve().parent
LINT = Path(sys.executable).with_name("lint-imports")


def _lint(src_dir: Path):
    env = {"PATH": "/usr/bin:/bin", "PYTHONPATH": str(src_dir), "HOME": str(src_dir)}
    return subprocess.run([str(LINT), "--config", str(ROOT / "pyproject.toml"), "--no-cache"],
                          cwd=src_dir, env=env, capture_output=True, text=True, timeout=120)


def test_the_layers_are_kept():
    out = _lint(PKG.parent)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "2 kept, 0 broken" in out.stdout


def test_an_upward_import_breaks_the_contract(tmp_path):
    copy = tmp_path / "src"
    shutil.copytree(PKG, copy / PKG.name, ignore=shutil.ignore_patterns("__pycache__"))
    leader = copy / PKG.name / "model" / "leader.py"
    leader.write_text(leader.read_text() + "\nfrom ..analysis import solo  # noqa: E402 (an upward import)\n")
    out = _lint(copy)
    assert out.returncode != 0
    assert "flapping_formations.model.leader -> flapping_formations.analysis.solo" in out.stdout


def test_importing_the_package_loads_no_heavy_library():
    code = ("import sys, flapping_formations\n"
            "heavy = sorted({m.split('.')[0] for m in sys.modules} & {'dask', 'distributed', 'matplotlib', 'sympy'})\n"
            "print(','.join(heavy))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip() == ""
