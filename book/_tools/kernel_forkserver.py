"""Start IPython kernels for the book build by forking a process that has the imports done.

Every chapter runs in its own fresh kernel process, as papermill expects.  Starting one
the ordinary way costs about 1.5 s of CPU before the first cell runs (interpreter,
ipykernel, then NumPy, SciPy, Matplotlib and SymPy imported by the chapter), twelve times
per build.  Here one *server* process imports those third-party modules once and then
forks a child for each kernel that papermill asks for; the child starts an ordinary
``ipykernel`` on the connection file it was given.  Nothing of this project's own code
is imported before the fork, so the chapter's recorded dependencies (``build.py``'s
final cell reads ``sys.modules``) are exactly what the chapter imported itself.

Two commands:

``serve SOCKET``
    Import the heavy modules, then fork a kernel per connection on the UNIX socket.
``kernel SOCKET -f CONNECTION_FILE``
    What the kernelspec runs (the build puts a ``python3`` kernelspec with this command
    first on ``JUPYTER_PATH``).  Hands its environment, working directory and standard
    streams to the server, forwards interrupt/terminate signals to the forked kernel and
    exits with it.  The kernel exits if this process dies.  When no server answers it
    becomes an ordinary ``ipykernel`` itself, so a build never depends on the server.
"""

from __future__ import annotations

import array
import json
import os
import select
import signal
import socket
import sys

PRELOAD = ("numpy", "scipy.integrate", "scipy.optimize", "scipy.linalg", "scipy.fft", "scipy.special",
           "matplotlib", "matplotlib.pyplot", "matplotlib.backends.backend_agg", "matplotlib.backends.backend_pdf",
           "sympy", "IPython", "ipykernel.kernelapp", "ipykernel.ipkernel", "matplotlib_inline.backend_inline",
           "yaml", "PIL.Image", "ipykernel.debugger", "IPython.core.debugger", "IPython.core.completerlib",
           "IPython.extensions.storemagic", "sqlite3", "psutil", "tornado.gen", "tornado.locks", "tornado.queues",
           "tornado.platform.asyncio", "IPython.core.ultratb", "IPython.core.oinspect", "IPython.core.logger",
           "stack_data", "pygments.lexers", "pygments.formatters", "faulthandler", "runpy")


def _recv_fds(sock, msglen, maxfds):
    fds = array.array("i")
    msg, ancdata, _flags, _addr = sock.recvmsg(msglen, socket.CMSG_LEN(maxfds * fds.itemsize))
    for level, kind, data in ancdata:
        if level == socket.SOL_SOCKET and kind == socket.SCM_RIGHTS:
            fds.frombytes(data[:len(data) - (len(data) % fds.itemsize)])
    return msg, list(fds)


def _child(conn, request, fds):
    """In the forked child: become the kernel described by ``request``."""
    signal.signal(signal.SIGCHLD, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    os.setsid()
    for target, fd in zip((0, 1, 2), fds):
        os.dup2(fd, target)
        os.close(fd)
    os.environ.clear()
    os.environ.update(request["env"])
    os.chdir(request["cwd"])
    sys.argv = [sys.executable, "-m", "ipykernel_launcher"] + request["kernel_args"]   # as a normal kernel sees it
    conn.sendall(json.dumps({"pid": os.getpid()}).encode() + b"\n")
    conn.close()
    try:  # leave with the client process (jupyter_client kills the client to kill the kernel)
        pidfd = os.pidfd_open(request["client_pid"])
    except (AttributeError, OSError):
        pidfd = None
    if pidfd is not None:
        import threading

        def watch():
            select.select([pidfd], [], [])
            os._exit(1)
        threading.Thread(target=watch, daemon=True, name="client-watch").start()
    argv = list(request["kernel_args"])     # the kernel's own options (-f CONNECTION_FILE ...), nothing else
    # settings that ipykernel and Matplotlib read from the environment at import time (in the
    # server, before this request existed) are applied again from the request's environment
    if os.environ.get("JPY_PARENT_PID"):
        argv.append(f"--IPKernelApp.parent_handle={int(os.environ['JPY_PARENT_PID'])}")
    if os.environ.get("MPLBACKEND") and "matplotlib" in sys.modules:
        sys.modules["matplotlib"].rcParams["backend"] = os.environ["MPLBACKEND"]
    if sys.path and sys.path[0] == os.path.dirname(os.path.abspath(__file__)):
        del sys.path[0]  # this script's folder, not a kernel's path entry
    from ipykernel import kernelapp
    kernelapp.launch_new_instance(argv=argv)
    os._exit(0)


def serve(path: str) -> None:
    import importlib
    for mod in PRELOAD:
        try:
            importlib.import_module(mod)
        except Exception:  # a missing optional module only costs time
            pass
    signal.signal(signal.SIGCHLD, signal.SIG_IGN)  # children are reaped by the kernel
    server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    tmp = f"{path}.{os.getpid()}"
    server.bind(tmp)
    server.listen(16)
    os.replace(tmp, path)  # the socket appears only when the server is ready
    parent = os.getppid()
    while True:
        ready, _, _ = select.select([server], [], [], 1.0)
        if os.getppid() != parent:  # the build went away
            break
        if not ready:
            continue
        conn, _ = server.accept()
        try:
            msg, fds = _recv_fds(conn, 1 << 20, 3)
            request = json.loads(msg.decode())
        except Exception:
            conn.close()
            continue
        if os.fork() == 0:
            server.close()
            try:
                _child(conn, request, fds)
            except BaseException:
                import traceback
                traceback.print_exc()
            finally:
                os._exit(1)
        for fd in fds:
            os.close(fd)
        conn.close()
    server.close()
    try:
        os.unlink(path)
    except OSError:
        pass


def kernel(path: str, argv: list[str]) -> int:
    request = {"kernel_args": list(argv), "env": dict(os.environ),
               "cwd": os.getcwd(), "client_pid": os.getpid()}
    try:
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        sock.connect(path)
        sock.sendmsg([json.dumps(request).encode()],
                     [(socket.SOL_SOCKET, socket.SCM_RIGHTS, array.array("i", [0, 1, 2]))])
        reply = b""
        while not reply.endswith(b"\n"):
            chunk = sock.recv(4096)
            if not chunk:
                raise ConnectionError("the kernel server closed the connection")
            reply += chunk
        pid = json.loads(reply.decode())["pid"]
        pidfd = os.pidfd_open(pid)
    except (OSError, ValueError, KeyError, ConnectionError):
        # no server (or it failed): be an ordinary kernel
        os.execv(sys.executable, [sys.executable, "-m", "ipykernel_launcher"] + argv)

    def forward(signum, _frame):
        try:
            os.kill(pid, signum)
        except ProcessLookupError:
            pass
        if signum == signal.SIGTERM:
            sys.exit(128 + signum)
    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT, signal.SIGUSR1, signal.SIGUSR2):
        signal.signal(s, forward)
    while True:
        try:
            ready, _, _ = select.select([pidfd], [], [])
        except InterruptedError:
            continue
        if ready:
            return 0


def kernelspec(folder, socket_path: str) -> None:
    """Write a ``python3`` kernelspec under ``folder/kernels`` that starts kernels through the server."""
    from pathlib import Path
    spec = Path(folder) / "kernels" / "python3"
    spec.mkdir(parents=True, exist_ok=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, str(Path(__file__).resolve()), "kernel", socket_path, "-f", "{connection_file}"],
        "display_name": "Python 3 (ipykernel)", "language": "python",
        "metadata": {"debugger": False}}, indent=1))


if __name__ == "__main__":
    if len(sys.argv) >= 3 and sys.argv[1] == "serve":
        serve(sys.argv[2])
    elif len(sys.argv) >= 3 and sys.argv[1] == "kernel":
        sys.exit(kernel(sys.argv[2], sys.argv[3:]))
    else:
        sys.exit(f"usage: {sys.argv[0]} serve SOCKET | kernel SOCKET -f CONNECTION_FILE")
