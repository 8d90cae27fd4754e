"""Chapter kernels forked from an interpreter that has already imported the heavy libraries.

Every chapter still runs in a fresh kernel process of its own.  What changes is how that
process comes to be: instead of a new interpreter that imports NumPy, SciPy, Matplotlib,
SymPy, IPython and ipykernel again (about 2.5 s of CPU per chapter on the 2-core build
machine, a sixth of the whole book's execution), the kernel is a ``fork`` of a *zygote*.

The zygote is one interpreter per papermill worker, started exactly as the kernel would be
(the kernel spec's executable, the kernel's environment, hence the same ``PYTHONPATH``,
warning filters and thread settings), which imports the third-party libraries in
``PRELOAD`` and then waits on a Unix socket.  It imports nothing of the repository, so a
chapter's dependency record (the repository modules found in ``sys.modules`` at its end)
is what it was with a fresh interpreter.  For each kernel the worker sends the kernel's
command line, environment and working directory, and its own stdout and stderr; the
zygote forks, and the child becomes the kernel (``ipykernel_launcher``'s two lines) in a
session of its own.  The worker manages it through :class:`ForkedKernel`, which has the
parts of ``subprocess.Popen`` that jupyter_client uses (``poll``, ``wait``,
``send_signal``, ``kill``), so interrupts, timeouts and shutdown work as before.

Used through :class:`ForkKernelManager` (``papermill.execute_notebook(...,
kernel_manager_class=ForkKernelManager)``).  It falls back to an ordinary kernel process
whenever the fork route does not apply: not an ipykernel command line, an environment that
differs from the zygote's in anything but the per-chapter variables (``JPY_*``,
``FLAPPING_*``), no ``fork`` on this platform, or a zygote that failed to start.  The
zygote ends when its worker does (it watches its parent), and takes its kernels with it;
a kernel also ends when its zygote is gone.  ``FLAPPING_BOOK_FORK_KERNELS=0`` turns the
route off.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import sys
import time

# Third-party modules every chapter imports (directly or through the package), in import order.
# After them, what saving a figure and simplifying imports on first use (the PDF backend with its
# font tools ~0.13 s, SymPy's units, which simplify() loads, ~0.3 s): each kernel would pay it again.
# Not matplotlib_inline: its import, inside a kernel, is what hooks the inline backend into IPython.
PRELOAD = ("numpy", "scipy", "scipy.linalg", "scipy.special", "scipy.integrate", "scipy.optimize",
           "scipy.interpolate", "sympy", "matplotlib", "matplotlib.pyplot", "IPython", "IPython.display",
           "ipykernel.kernelapp", "yaml", "matplotlib.backends.backend_agg",
           "matplotlib.backends.backend_pdf", "sympy.physics.units", "tqdm")
SWITCH = "FLAPPING_BOOK_FORK_KERNELS"
PER_KERNEL = ("JPY_", "FLAPPING_")    # environment variables that may differ between the kernels of one zygote


def _same_interpreter_env(a: dict, b: dict) -> bool:
    def strip(env):
        return {k: v for k, v in env.items() if not k.startswith(PER_KERNEL)}
    return strip(a) == strip(b)


# ------------------------------------------------------------------ the zygote process

def _warm_mathtext() -> None:
    """Build Matplotlib's mathtext grammar (~0.14 s, kept on the class by the first ``$...$`` label).

    Only the pyparsing grammar: no font is opened here, since a FreeType face keeps its file
    open and forked kernels reading glyphs through one shared file offset would interfere.
    """
    try:
        from matplotlib import _mathtext, mathtext
        if getattr(mathtext.MathTextParser, "_parser", False) is None:
            mathtext.MathTextParser._parser = _mathtext.Parser()
    except Exception:   # another Matplotlib: the kernel builds it on first use
        pass


def die_with_parent(sig: int = signal.SIGKILL) -> None:
    """Have the kernel send this process ``sig`` when its parent dies (Linux ``PR_SET_PDEATHSIG``).

    A build killed with SIGKILL cannot end its children; with this on every long-lived helper
    (papermill workers, the zygote, each forked kernel, the HTML process) the whole tree goes with
    it, and nothing is left holding the caller's pipe.  Elsewhere it does nothing.
    """
    if not sys.platform.startswith("linux"):
        return
    import ctypes
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, int(sig), 0, 0, 0)   # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        return
    if os.getppid() == 1:          # the parent died before the call: follow it now
        os._exit(1)


def die_with(pid: int) -> None:
    """Exit at once when process ``pid`` exits (a daemon thread waiting on its pidfd; Linux 5.3+).

    For the papermill workers: their parent is multiprocessing's fork server, which itself lives
    as long as any worker holds its "alive" pipe, so only the build's own death can end them.
    """
    try:
        fd = os.pidfd_open(pid)
    except (AttributeError, OSError):
        return
    import select
    import threading

    def watch():
        select.select([fd], [], [])
        os._exit(1)                # the zygote and its kernels follow (die_with_parent)
    threading.Thread(target=watch, name="die-with-build", daemon=True).start()


def _zygote_main(sock_path: str) -> None:
    die_with_parent(signal.SIGTERM)        # SIGTERM: the zygote removes its socket folder on the way out
    import importlib
    import selectors
    for name in PRELOAD:
        try:
            importlib.import_module(name)
        except ImportError:
            pass
    _warm_mathtext()
    # SIGTERM (the build ending its processes) leaves through the cleanup below
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(sock_path)
    listener.listen(8)
    parent = os.getppid()
    sys.stdout.write("ready\n")
    sys.stdout.flush()
    os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
    sel = selectors.DefaultSelector()
    sel.register(listener, selectors.EVENT_READ)
    kernels: dict[int, socket.socket] = {}   # pid -> the worker's connection for that kernel
    try:
        while os.getppid() == parent:
            for _key, _ in sel.select(timeout=0.1):
                conn, _ = listener.accept()
                pid = _spawn(conn, listener, kernels)
                if pid:
                    kernels[pid] = conn
            for pid in list(kernels):
                done, status = os.waitpid(pid, os.WNOHANG)
                if done:
                    code = os.waitstatus_to_exitcode(status)
                    try:
                        kernels[pid].sendall(json.dumps({"exit": code}).encode() + b"\n")
                    except OSError:
                        pass
                    kernels.pop(pid).close()
    finally:   # the worker is gone (or this process is ending): so are its kernels and its socket
        for pid in kernels:
            try:
                os.killpg(pid, signal.SIGKILL)
            except OSError:
                pass
        shutil.rmtree(os.path.dirname(sock_path), ignore_errors=True)


def _spawn(conn: socket.socket, listener: socket.socket, kernels: dict) -> int | None:
    conn.settimeout(10.0)     # a client that stalls mid-request does not hold up the others for long
    fds: list[int] = []
    try:
        msg, fds, _flags, _addr = socket.recv_fds(conn, 1 << 20, 2)
        size = int.from_bytes(msg[:8], "big") if len(msg) >= 8 else -1
        while 0 <= size and len(msg) < 8 + size:     # a stream socket may deliver the request in pieces
            chunk = conn.recv(1 << 20)
            if not chunk:
                break
            msg += chunk
        req = json.loads(msg[8:8 + size].decode()) if len(msg) == 8 + size and len(fds) == 2 else None
        conn.settimeout(None)
    except (OSError, ValueError):
        req = None
    if req is None:
        for fd in fds:
            os.close(fd)
        conn.close()
        return None
    pid = os.fork()
    if pid:
        for fd in fds:
            os.close(fd)
        conn.sendall(json.dumps({"pid": pid}).encode() + b"\n")
        return pid
    # the child: becomes the kernel
    code = 1
    try:
        die_with_parent()
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        os.setsid()
        listener.close()
        for other in kernels.values():
            other.close()
        conn.close()
        null = os.open(os.devnull, os.O_RDONLY)
        os.dup2(null, 0)
        os.dup2(fds[0], 1)
        os.dup2(fds[1], 2)
        for fd in (null, *fds):
            os.close(fd)
        os.chdir(req["cwd"])
        os.environ.clear()
        os.environ.update(req["env"])
        sys.argv = ["ipykernel_launcher", *req["argv"]]
        del sys.path[0]       # this script's folder; `python -m ipykernel_launcher` removes its '' the same way
        _watch(os.getppid(), int(req["worker"]))
        from ipykernel import kernelapp
        try:
            kernelapp.launch_new_instance()
            code = 0
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        import atexit
        atexit._run_exitfuncs()
    except BaseException:   # noqa: BLE001 - a kernel that cannot start says why on its stderr
        import traceback
        traceback.print_exc()
    finally:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code)


def _watch(zygote: int, worker: int) -> None:
    """End this kernel once its zygote or the worker that asked for it is gone."""
    import threading

    def run():
        while True:
            time.sleep(0.5)
            try:
                os.kill(worker, 0)
            except ProcessLookupError:
                os._exit(1)
            if os.getppid() != zygote:
                os._exit(1)
    threading.Thread(target=run, name="kernelfork-watch", daemon=True).start()


# ------------------------------------------------------------------ the worker's side

class ForkedKernel:
    """The part of ``subprocess.Popen`` that jupyter_client's provisioner uses, for a forked kernel."""

    stdin = stdout = stderr = None

    def __init__(self, conn: socket.socket, pid: int):
        self._conn, self.pid, self.returncode = conn, pid, None
        self._buf = b""

    def _read(self, block: bool, timeout: float | None = None) -> None:
        if self.returncode is not None:
            return
        self._conn.settimeout(timeout if block else 0.0)
        try:
            while b"\n" not in self._buf:
                chunk = self._conn.recv(4096)
                if not chunk:    # the zygote is gone without a word: the kernel went with it
                    self.returncode = -signal.SIGKILL
                    return
                self._buf += chunk
        except (BlockingIOError, socket.timeout):
            return
        self.returncode = int(json.loads(self._buf.split(b"\n", 1)[0])["exit"])
        self._conn.close()

    def poll(self):
        self._read(block=False)
        return self.returncode

    def wait(self, timeout: float | None = None):
        self._read(block=True, timeout=timeout)
        if self.returncode is None:
            import subprocess
            raise subprocess.TimeoutExpired(f"kernel {self.pid}", timeout)
        return self.returncode

    def send_signal(self, sig: int) -> None:
        if self.poll() is None:
            os.kill(self.pid, sig)

    def terminate(self) -> None:
        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


class _Zygote:
    """This worker's zygote (started at the first kernel, with that kernel's environment)."""

    def __init__(self, python: list[str], env: dict):
        import subprocess
        import tempfile
        self.python, self.env = list(python), dict(env)
        self.dir = tempfile.mkdtemp(prefix="ff-zygote-")
        self.path = os.path.join(self.dir, "socket")
        self.proc = subprocess.Popen([*python, os.path.abspath(__file__), "--zygote", self.path], env=self.env,
                                     stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, cwd=self.dir)
        line = self.proc.stdout.readline()
        if line.strip() != b"ready":
            self.proc.kill()
            shutil.rmtree(self.dir, ignore_errors=True)
            raise RuntimeError(f"the kernel zygote did not start (exit {self.proc.wait()})")
        import atexit
        atexit.register(self.close)

    def spawn(self, argv: list[str], env: dict, cwd: str) -> ForkedKernel:
        conn = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        conn.connect(self.path)
        req = json.dumps({"argv": argv, "env": env, "cwd": cwd, "worker": os.getpid()}).encode()
        socket.send_fds(conn, [len(req).to_bytes(8, "big") + req], [sys.stdout.fileno(), sys.stderr.fileno()])
        buf = b""
        while b"\n" not in buf:
            chunk = conn.recv(4096)
            if not chunk:
                raise RuntimeError("the kernel zygote closed the connection before forking")
            buf += chunk
        first, rest = buf.split(b"\n", 1)
        kernel = ForkedKernel(conn, int(json.loads(first)["pid"]))
        kernel._buf = rest
        return kernel

    def close(self) -> None:
        """End the zygote (it removes its socket folder itself; a worker that is killed, or that
        leaves through ``os._exit`` as multiprocessing workers do, never gets here)."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5)
            except Exception:   # noqa: BLE001
                self.proc.kill()
        shutil.rmtree(self.dir, ignore_errors=True)


_ZYGOTE: _Zygote | None = None


def _zygote_for(python: list[str], env: dict) -> _Zygote | None:
    global _ZYGOTE
    if _ZYGOTE is not None and (_ZYGOTE.proc.poll() is not None or _ZYGOTE.python != python
                                or not _same_interpreter_env(_ZYGOTE.env, env)):
        return None     # it died, or this kernel wants another interpreter set-up: launch it normally
    if _ZYGOTE is None:
        _ZYGOTE = _Zygote(python, env)
    return _ZYGOTE


def _fork_argv(cmd: list[str]) -> tuple[list[str], list[str]] | None:
    """For ``<python> [-X... options] -m ipykernel_launcher ARGS``: the interpreter (with its
    options, which the zygote is started with) and ARGS; None for any other command line."""
    if not cmd or not os.path.basename(cmd[0]).startswith("python"):
        return None
    i = 1
    while i < len(cmd) and cmd[i].startswith("-X") and len(cmd[i]) > 2:   # -Xfrozen_modules=off and the like
        i += 1
    if cmd[i:i + 2] != ["-m", "ipykernel_launcher"]:
        return None
    return cmd[:i], cmd[i + 2:]


def enabled() -> bool:
    return hasattr(os, "fork") and hasattr(socket, "send_fds") and os.environ.get(SWITCH, "1") != "0"


def _classes():
    from jupyter_client.manager import AsyncKernelManager
    from jupyter_client.provisioning.local_provisioner import LocalProvisioner

    class ForkProvisioner(LocalProvisioner):
        """LocalProvisioner whose ipykernel processes are forks of the worker's zygote."""

        async def launch_kernel(self, cmd, **kwargs):
            parts = _fork_argv(cmd)
            env = dict(kwargs.get("env") or os.environ)
            zyg = None
            if parts is not None and enabled():
                python, argv = parts
                try:
                    zyg = _zygote_for(python, env)
                except (OSError, RuntimeError) as exc:
                    print(f"kernelfork: {exc}; starting the kernel as a new interpreter", file=sys.stderr)
            cwd = str(kwargs.get("cwd") or os.getcwd())
            if zyg is not None:
                try:
                    self.process = zyg.spawn(argv, env, cwd)
                except (OSError, RuntimeError, ValueError) as exc:
                    print(f"kernelfork: the zygote did not fork ({exc}); starting the kernel as a new interpreter",
                          file=sys.stderr)
                    zyg = None
            if zyg is None:
                return await super().launch_kernel(cmd, **kwargs)
            self.pid = self.pgid = self.process.pid      # the kernel leads a session (and group) of its own
            self.cwd = cwd
            return self.connection_info

    class ForkKernelManager(AsyncKernelManager):
        """AsyncKernelManager that launches its kernel through :class:`ForkProvisioner`."""

        async def _async_pre_start_kernel(self, **kw):
            import uuid
            self.kernel_id = self.kernel_id or kw.pop("kernel_id", str(uuid.uuid4()))
            if self.provisioner is None:
                self.provisioner = ForkProvisioner(kernel_id=self.kernel_id, kernel_spec=self.kernel_spec, parent=self)
            return await super()._async_pre_start_kernel(**kw)

    return ForkProvisioner, ForkKernelManager


ForkProvisioner, ForkKernelManager = _classes() if __name__ != "__main__" else (None, None)


if __name__ == "__main__" and sys.argv[1:2] == ["--zygote"]:
    _zygote_main(sys.argv[2])
