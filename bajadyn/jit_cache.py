"""Where the compiled numba kernels are cached, and the message while they compile.

numba compiles the kernels on their first call and caches the machine code
(``cache=True``).  By default it writes the cache next to the sources
(``__pycache__``), which a non-editable install in a system or shared
site-packages usually cannot write: every run would compile again (minutes).
:func:`configure` (called by ``import bajadyn``, before any kernel module
imports numba) therefore points ``NUMBA_CACHE_DIR`` at a per-user cache
directory unless the user set it.  numba keys each entry by its own source
file's path and modification time only, yet it links the code of callees in
other files into the caller's entry: after a change of ``mount.py`` the cached
``exchange.vehicle_kinematics`` kept running the old mount fit (found in
session 10).  The directory is therefore one per content of the package's
kernel sources (`kernel_fingerprint`): any change of a kernel file compiles
everything once more, and no stale callee is loaded from that folder.  Not
covered: a ``NUMBA_CACHE_DIR`` the user sets (clear it after an upgrade) and
numba's own ``__pycache__`` fallback when the user cache cannot be written;
folders of earlier sources are not pruned.

:func:`announce_compile` prints one line on stderr before a run's first
kernel call when those kernels are not in the cache yet, so a first run does
not look hung.
"""
from __future__ import annotations

import hashlib
import logging
import os
import sys
import tempfile

__all__ = ["default_cache_dir", "configure", "is_cached", "announce_compile", "kernel_only",
           "kernel_fingerprint"]

PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))


def kernel_fingerprint(root=PACKAGE_DIR):
    """12 hex digits of a hash of the path and text of every ``.py`` file
    under ``root`` that defines numba kernels (mentions ``njit`` or
    ``kernel_only``).  Reads the sources (~2 ms), never imports them."""
    h = hashlib.sha1()
    for folder, dirs, files in os.walk(root):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for name in sorted(files):
            if not name.endswith(".py"):
                continue
            path = os.path.join(folder, name)
            with open(path, "rb") as f:
                text = f.read()
            if b"njit" in text or b"kernel_only" in text:
                h.update(os.path.relpath(path, root).replace(os.sep, "/").encode() + b"\0")
                h.update(text + b"\0")
    return h.hexdigest()[:12]


def default_cache_dir():
    """The per-user numba cache directory of these kernel sources:
    ``$XDG_CACHE_HOME/bajadyn/numba/<kernel_fingerprint>``
    (``~/.cache/bajadyn/numba/...``; ``%LOCALAPPDATA%\\bajadyn\\numba\\...`` on
    Windows)."""
    if sys.platform == "win32" and os.environ.get("LOCALAPPDATA"):
        base = os.environ["LOCALAPPDATA"]
    else:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "bajadyn", "numba", kernel_fingerprint())


def _writable(path):
    try:
        os.makedirs(path, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
        return True
    except OSError:
        return False


def configure():
    """Set ``NUMBA_CACHE_DIR`` to :func:`default_cache_dir` when the user has
    not set it, numba is not imported yet (it reads the variable once, at
    import) and the directory can be written (else numba's own default
    stays: an unwritable cache directory would make every kernel module fail
    to import).  Returns the directory numba will use, or None for numba's
    default."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return os.environ["NUMBA_CACHE_DIR"]
    if "numba" in sys.modules:
        return None
    path = default_cache_dir()
    if not _writable(path):
        return None
    os.environ["NUMBA_CACHE_DIR"] = path
    return path


def is_cached(dispatcher):
    """True if numba's cache holds a current entry for ``dispatcher`` (an
    ``@njit(cache=True)`` function): its index file exists, was written by
    this numba version and matches the source file's stamp.  Reads one small
    index file; never compiles.  A Python entry with a ``kernel`` attribute
    (``bajadyn.occupant.refs.entry``) stands for that dispatcher."""
    dispatcher = getattr(dispatcher, "kernel", dispatcher)
    try:
        index = dispatcher._cache._cache_file._load_index()  # numba internals, guarded
    except Exception:  # noqa: BLE001 - no cache (disabled) or another numba layout
        return False
    return bool(index)


def announce_compile(*dispatchers, what="kernels"):
    """Print a line on stderr if any of ``dispatchers`` is not cached yet, i.e.
    the next call compiles.  Silent when logging is set above WARNING
    (``bajadyn -q``).  Returns True when it announced."""
    if all(is_cached(d) for d in dispatchers):
        return False
    if logging.getLogger("bajadyn").isEnabledFor(logging.WARNING):
        where = os.environ.get("NUMBA_CACHE_DIR") or "numba's default cache"
        print(f"compiling {what}, once per installation (a few minutes; cached in {where}) ...",
              file=sys.stderr, flush=True)
    return True


def kernel_only(fn):
    """``@njit(cache=True, nogil=True)`` without the CPython wrapper, for
    kernels only other kernels call.  numba compiles with every function a
    wrapper that unboxes each argument from Python, and numba links a
    callee's code (wrapper included) into every caller's.  Such a
    function called from Python would crash the interpreter, so a Python
    call raises TypeError instead.  With ``NUMBA_DISABLE_JIT=1`` the plain
    function is returned (callable from Python)."""
    from numba import njit
    from numba.core.registry import CPUDispatcher

    disp = njit(cache=True, nogil=True, no_cpython_wrapper=True)(fn)
    if isinstance(disp, CPUDispatcher):
        disp.__class__ = _KernelOnlyDispatcher()
    return disp


_KERNEL_ONLY = []


def _KernelOnlyDispatcher():
    """The CPUDispatcher subclass whose Python call raises (made on first use:
    this module must not import numba at import time)."""
    if not _KERNEL_ONLY:
        from numba.core.registry import CPUDispatcher

        class KernelOnlyDispatcher(CPUDispatcher):
            def __call__(self, *args, **kws):
                raise TypeError(f"{self.py_func.__module__}.{self.py_func.__qualname__} has no "
                                "CPython wrapper (jit_cache.kernel_only): call it from a kernel, "
                                "not from Python")

        _KERNEL_ONLY.append(KernelOnlyDispatcher)
    return _KERNEL_ONLY[0]
