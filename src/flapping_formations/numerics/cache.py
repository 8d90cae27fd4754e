"""One content-addressed disk cache for derived artifacts (SymPy derivations, lambdified
source, the errata checks), verified before anything read from it is used.

The cache is on only when the environment variable ``FLAPPING_FORMATIONS_CACHE`` names a
folder (the book build sets it, so that the chapters of one build share their
derivations, and the test suite sets it to its quick book's folder, so that the book and the
test workers derive each artifact once); without it every artifact is computed afresh.

Layout inside the folder::

    objects/<sha256>          an entry: a JSON header line, then the payload bytes
    refs/<kind>/<key>         the sha256 of the entry that holds the artifact for key
    locks/<kind>-<key>        one process computes an artifact, the others wait for it

The ``key`` names what the artifact was computed from: a hash of the source files it
derives from (passed by the caller and recorded, see :func:`used_files`), the versions of
the libraries involved, and the artifact's name.  An entry is used only if the SHA-256 of
its bytes equals the name it is stored under *and* its header repeats the kind and key it
was asked for; anything else (an edited, truncated or foreign file) is discarded and the
artifact computed again, with one warning naming the file.

Entries hold data only (JSON, ``.npz`` read with ``allow_pickle=False``): the callers' ``decode``
never unpickles, evaluates or compiles what it reads, and checks what it rebuilds (keys,
types, shapes, finiteness); an entry that fails is computed again, never fatal.  The checksum
guards against damage, not against a forger (who can recompute it): a forged entry can at
worst be wrong data of the right form, never code.

A folder that cannot be written (read-only, another user's, a full disk) costs only time:
one warning, then every artifact is computed (entries that can be read are still used).

The files a process keyed its artifacts on are listed by :func:`used_files`; the book
build records them as dependencies of the chapter, so a chapter that got an artifact
from the cache (without importing the modules that derive it) still re-runs when those
sources change.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import warnings
from pathlib import Path

ENV = "FLAPPING_FORMATIONS_CACHE"

_used: set[Path] = set()
_warned: set[str] = set()


class CacheWarning(UserWarning):
    """An entry of the disk cache was damaged, forged or unusable, or the folder not writable."""


def warn(what, why: str, once: str | None = None) -> None:
    """One warning line naming the cache file (``once``: at most one per process for that reason)."""
    if once is not None:
        if once in _warned:
            return
        _warned.add(once)
    warnings.warn(f"flapping_formations cache: {what}: {why}", CacheWarning, stacklevel=3)


def folder() -> Path | None:
    """The cache folder, or ``None`` when the disk cache is off."""
    value = os.environ.get(ENV)
    return Path(value) if value else None


def used_files() -> list[Path]:
    """Source files that keys of this process were computed from (absolute paths)."""
    return sorted(_used)


def key(name: str, files, *extra: str) -> str:
    """A cache key: ``name``, the content of ``files`` and the ``extra`` strings, hashed."""
    h = hashlib.sha256(name.encode() + b"\0")
    for f in sorted(Path(f).resolve() for f in files):
        _used.add(f)
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    for e in extra:
        h.update(str(e).encode() + b"\0")
    return h.hexdigest()


def _paths(root: Path, kind: str, k: str):
    return root / "refs" / kind / k, root / "locks" / f"{kind}-{k}"


def _header(kind: str, k: str) -> bytes:
    return json.dumps({"kind": kind, "key": k}, sort_keys=True).encode() + b"\n"


def load(kind: str, k: str) -> bytes | None:
    """The verified payload stored for ``(kind, k)``, or ``None`` (absent, or failed verification)."""
    root = folder()
    if root is None:
        return None
    ref, _ = _paths(root, kind, k)
    try:
        digest = ref.read_text().strip()
        if len(digest) != 64 or any(c not in "0123456789abcdef" for c in digest):
            raise ValueError("malformed reference")
        data = (root / "objects" / digest).read_bytes()
    except (OSError, ValueError):
        return None
    if hashlib.sha256(data).hexdigest() != digest:   # damaged entry
        warn(root / "objects" / digest, "damaged (its SHA-256 differs from its name); discarded and computed again")
        _discard(ref, root / "objects" / digest)
        return None
    head = _header(kind, k)
    if not data.startswith(head):                     # a sound entry, but for another key
        warn(root / "objects" / digest, f"holds another artifact than {kind} {k[:12]}; computed again")
        _discard(ref)
        return None
    return data[len(head):]


def _discard(*paths: Path) -> None:
    for p in paths:
        try:
            p.unlink()
        except OSError:
            pass


def _write_atomic(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_bytes(data)
        tmp.replace(path)
    except OSError:
        tmp.unlink(missing_ok=True)   # a full disk leaves no partial file behind
        raise


def store(kind: str, k: str, payload: bytes) -> None:
    """Store ``payload`` for ``(kind, k)`` (no-op when the cache is off; failures are ignored)."""
    root = folder()
    if root is None:
        return
    data = _header(kind, k) + payload
    digest = hashlib.sha256(data).hexdigest()
    ref, _ = _paths(root, kind, k)
    try:
        _write_atomic(root / "objects" / digest, data)
        _write_atomic(ref, digest.encode())
    except OSError as exc:  # a read-only or full disk costs only time
        warn(root, f"cannot be written ({exc.strerror or exc}); artifacts are computed without it",
             once="unwritable")


def cached(kind: str, k: str, compute, encode, decode):
    """``decode(payload)`` of the verified entry for ``(kind, k)``, else ``compute()`` (then stored).

    ``encode(value) -> bytes`` may return ``None`` for a value that is not to be stored.
    With the cache on, one process computes a missing artifact while concurrent ones wait
    for it (file lock) instead of computing the same thing.  An entry that verifies but
    cannot be decoded (``decode`` raises: malformed, or written by other library versions) is
    computed again, with one warning.  A folder where the lock cannot be made (read-only)
    is read without it.
    """
    root = folder()
    if root is None:
        return compute()
    import fcntl
    _, lock_path = _paths(root, kind, k)
    with contextlib.ExitStack() as stack:
        try:
            lock_path.parent.mkdir(parents=True, exist_ok=True)
            lock = stack.enter_context(open(lock_path, "w"))
            fcntl.flock(lock, fcntl.LOCK_EX)
        except OSError as exc:   # not writable: no lock (nor stored results), only time lost
            warn(root, f"cannot be written ({exc.strerror or exc}); artifacts are computed without it",
                 once="unwritable")
        payload = load(kind, k)
        if payload is not None:
            try:
                return decode(payload)
            except Exception as exc:  # malformed data, or verified bytes from another library version
                warn(_paths(root, kind, k)[0], f"entry cannot be used ({type(exc).__name__}: {exc}"[:300]
                     + "); computed again")
        value = compute()
        data = encode(value)
        if data is not None:
            store(kind, k, data)
        return value
