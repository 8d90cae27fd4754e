"""Chapter kernels forked from a preloaded zygote (book/_tools/kernelfork.py) behave like fresh ones.

Each test runs papermill on a one-cell notebook in a separate Python process (a stand-in for a
build worker), once through ``ForkKernelManager`` and, where the test compares, once through
jupyter_client's ordinary kernel manager: the reference is a kernel started as a new interpreter.
"""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
TOOLS = ROOT / "book" / "_tools"

PROBE = """\
import json, os, sys
print("probe " + json.dumps({"pid": os.getpid(), "ppid": os.getppid(), "sid": os.getsid(0), "cwd": os.getcwd(),
                            "path": sys.path, "output": os.environ.get("FLAPPING_FORMATIONS_OUTPUT"),
                            "preloaded": sorted(m for m in ("numpy", "sympy", "matplotlib.pyplot") if m in sys.modules),
                            "repository": sorted(m for m in sys.modules if m.split(".")[0] in ("flapping_formations", "figindex")),
                            "backend": os.environ.get("MPLBACKEND"), "warnings": sys.warnoptions}))
"""

RUNNER = """\
import json, os, sys, time
sys.path.insert(0, {tools!r})
import nbformat, papermill
from kernelfork import ForkKernelManager
spec = json.loads(sys.argv[1])
extra = {{"kernel_manager_class": ForkKernelManager}} if spec["fork"] else {{}}
report = []
for i, env in enumerate(spec["envs"]):
    os.environ.update(env)
    code = spec["code"][i] if isinstance(spec["code"], list) else spec["code"]
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(code)])
    nb.metadata["kernelspec"] = {{"name": "python3", "display_name": "Python 3", "language": "python"}}
    src, out = os.path.join(spec["dir"], f"in{{i}}.ipynb"), os.path.join(spec["dir"], f"out{{i}}.ipynb")
    nbformat.write(nb, src)
    t0 = time.perf_counter()
    try:
        papermill.execute_notebook(src, out, kernel_name="python3", cwd=spec["dir"], progress_bar=False,
                                   execution_timeout=spec.get("timeout"), **extra)
        error = None
    except Exception as exc:
        error = type(exc).__name__ + ": " + str(exc)[-300:]
    text = "".join(o.get("text", "") for c in nbformat.read(out, as_version=4).cells for o in c.get("outputs", [])) \\
        if os.path.exists(out) else ""
    report.append({{"error": error, "text": text, "seconds": time.perf_counter() - t0}})
print("REPORT " + json.dumps(report))
"""


def run(tmp_path, code, *, fork=True, envs=({},), timeout=None, wait=True):
    spec = {"fork": fork, "envs": list(envs), "code": code, "dir": str(tmp_path), "timeout": timeout}
    script = tmp_path / "runner.py"
    script.write_text(RUNNER.format(tools=str(TOOLS)))
    (tmp_path / "tmp").mkdir(exist_ok=True)     # where the zygote's socket folder goes (and must be gone from)
    env = dict(os.environ, MPLBACKEND="agg", PYTHONWARNINGS="ignore::DeprecationWarning",
               TMPDIR=str(tmp_path / "tmp"))
    proc = subprocess.Popen([sys.executable, str(script), json.dumps(spec)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    if not wait:
        return proc
    out, err = proc.communicate(timeout=240)
    line = next((ln for ln in out.splitlines() if ln.startswith("REPORT ")), None)
    assert line, err[-3000:]
    return json.loads(line[len("REPORT "):])


def _sleeping_kernel(tmp_path):
    """A runner whose kernel sleeps: (runner process, kernel pid, zygote pid) once the kernel has started."""
    code = "import os, time\nopen('kernel.pid', 'w').write(f'{os.getpid()} {os.getppid()}')\ntime.sleep(300)"
    proc = run(tmp_path, code, wait=False)
    marker = tmp_path / "kernel.pid"
    for _ in range(600):
        if marker.exists() and marker.read_text().strip():
            break
        time.sleep(0.1)
    kernel, zygote = map(int, marker.read_text().split())
    return proc, kernel, zygote


def _gone(pid, wait):
    """Whether process ``pid`` has ended (or is a zombie) within ``wait`` seconds (from /proc)."""
    deadline = time.monotonic() + wait
    while True:
        try:
            if Path(f"/proc/{pid}/stat").read_text().split(") ")[1][0] == "Z":
                return True
        except OSError:
            return True
        if time.monotonic() > deadline:
            return False
        time.sleep(0.1)


def probe(result):
    return json.loads(result["text"].split("probe ", 1)[1].splitlines()[0])


def test_a_forked_kernel_is_a_fresh_kernel_with_the_libraries_already_imported(tmp_path):
    forked = run(tmp_path, PROBE, envs=[{"FLAPPING_FORMATIONS_OUTPUT": "/a"}, {"FLAPPING_FORMATIONS_OUTPUT": "/b"}])
    plain = run(tmp_path, PROBE, fork=False)
    assert all(r["error"] is None for r in forked + plain), (forked, plain)
    one, two, ref = probe(forked[0]), probe(forked[1]), probe(plain[0])
    assert one["pid"] != two["pid"]                                    # a new process per notebook
    assert one["ppid"] == two["ppid"] != ref["ppid"]                   # both forked from one zygote
    assert one["sid"] == one["pid"]                                    # in a session of its own, as jupyter_client starts kernels
    assert one["preloaded"] == ["matplotlib.pyplot", "numpy", "sympy"] and ref["preloaded"] == []
    assert one["repository"] == [] == ref["repository"]                # nothing of the repository before the chapter imports it
    for key in ("cwd", "path", "backend", "warnings"):                 # the interpreter a fresh kernel would have been
        assert one[key] == ref[key], key
    assert (one["output"], two["output"]) == ("/a", "/b")              # each kernel's own environment
    assert list((tmp_path / "tmp").glob("ff-zygote-*")) == []          # the zygote's socket folder went with it


def test_a_kernel_wanting_another_environment_starts_as_a_new_interpreter(tmp_path):
    res = run(tmp_path, PROBE, envs=[{}, {"PYTHONWARNINGS": "ignore"}])
    assert all(r["error"] is None for r in res), res
    first, second = probe(res[0]), probe(res[1])
    assert first["preloaded"] and not second["preloaded"]
    assert second["warnings"] == ["ignore"]


def test_a_kernel_that_dies_is_reported_not_waited_for(tmp_path):
    res = run(tmp_path, "import os\nos._exit(3)")
    assert res[0]["error"] and "DeadKernel" in res[0]["error"], res
    assert res[0]["seconds"] < 60


def test_a_cell_over_its_timeout_is_interrupted_and_the_kernel_ended(tmp_path):
    code = "import os, time\nopen('kernel.pid', 'w').write(str(os.getpid()))\ntime.sleep(300)"
    res = run(tmp_path, code, timeout=3)
    assert res[0]["error"] and ("Timeout" in res[0]["error"] or "timed out" in res[0]["error"]), res
    pid = int((tmp_path / "kernel.pid").read_text())
    assert _gone(pid, wait=5.0), f"kernel {pid} still running after the timeout"


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads the process table from /proc")
def test_killing_the_worker_ends_its_zygote_and_kernels(tmp_path):
    proc, kernel, zygote = _sleeping_kernel(tmp_path)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert _gone(kernel, wait=10.0) and _gone(zygote, wait=10.0)
    assert list((tmp_path / "tmp").glob("ff-zygote-*")) == []          # removed by the zygote itself


def test_the_build_ending_the_zygote_removes_its_socket_folder(tmp_path):
    """SIGTERM, as the build's Ctrl-C handling sends to every process it started."""
    proc, kernel, zygote = _sleeping_kernel(tmp_path)
    assert len(list((tmp_path / "tmp").glob("ff-zygote-*"))) == 1
    os.kill(zygote, signal.SIGTERM)
    for _ in range(100):
        if not list((tmp_path / "tmp").glob("ff-zygote-*")):
            break
        time.sleep(0.1)
    assert list((tmp_path / "tmp").glob("ff-zygote-*")) == []
    proc.kill()
    proc.wait()


def test_a_malformed_request_does_not_stop_the_zygote(tmp_path):
    """A client that sends garbage (or hangs up) is dropped; the next kernel is still forked."""
    garbage = textwrap.dedent("""\
        import os, socket
        path = open(f"/proc/{os.getppid()}/cmdline").read().split("\\0")[-2]
        for payload in (b"not json", (5).to_bytes(8, "big") + b"{", b""):
            s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            s.connect(path)
            s.sendall(payload)
            s.close()
        print("sent")
        """)
    res = run(tmp_path, [PROBE + garbage, PROBE], envs=[{}, {}])      # one worker, so one zygote, for both
    assert all(r["error"] is None for r in res) and "sent" in res[0]["text"], res
    assert probe(res[0])["ppid"] == probe(res[1])["ppid"] and probe(res[1])["preloaded"]


def test_the_switch_turns_the_route_off(tmp_path):
    res = run(tmp_path, PROBE, envs=[{"FLAPPING_BOOK_FORK_KERNELS": "0"}])
    assert res[0]["error"] is None and probe(res[0])["preloaded"] == []
