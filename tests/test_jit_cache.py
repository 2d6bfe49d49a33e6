"""The numba cache location and the cold-compile message (bajadyn.jit_cache)."""
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _python(code, env, cwd):
    env = dict(env, PYTHONPATH=os.pathsep.join([str(cwd), str(ROOT)]))
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=env,
                          capture_output=True, text=True, cwd=cwd, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return proc


def _base_env():
    env = dict(os.environ)
    env.pop("NUMBA_CACHE_DIR", None)
    return env


def test_user_cache_dir_by_default(tmp_path):
    env = dict(_base_env(), XDG_CACHE_HOME=str(tmp_path / "xdg"))
    out = _python("""
        import os, bajadyn, numba.core.config as c
        print(os.environ["NUMBA_CACHE_DIR"]); print(c.CACHE_DIR)
        """, env, tmp_path).stdout.split()
    from bajadyn.jit_cache import kernel_fingerprint
    want = str(tmp_path / "xdg" / "bajadyn" / "numba" / kernel_fingerprint())
    assert out == [want, want]
    assert Path(want).is_dir()


def test_cache_dir_follows_the_kernel_sources(tmp_path):
    """numba keys a cached kernel by its own file only, but links callees of
    other files into it: the cache directory is one per content of the
    kernel files (a changed callee file must not leave its callers' stale
    code in use), and ignores files without kernels."""
    from bajadyn.jit_cache import kernel_fingerprint
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "a.py").write_text("from numba import njit\n@njit\ndef f(x):\n    return x\n")
    (pkg / "sub" / "b.py").write_text("from numba import njit\n@njit\ndef g(x):\n    return x\n")
    (pkg / "cli.py").write_text("print('no kernels')\n")
    fp = kernel_fingerprint(pkg)
    assert len(fp) == 12 and fp == kernel_fingerprint(pkg)
    (pkg / "cli.py").write_text("print('still no kernels')\n")
    assert kernel_fingerprint(pkg) == fp
    (pkg / "sub" / "b.py").write_text("from numba import njit\n@njit\ndef g(x):\n    return 2 * x\n")
    assert kernel_fingerprint(pkg) != fp


def test_user_setting_wins(tmp_path):
    env = dict(_base_env(), XDG_CACHE_HOME=str(tmp_path / "xdg"),
               NUMBA_CACHE_DIR=str(tmp_path / "mine"))
    out = _python("import os, bajadyn; print(os.environ['NUMBA_CACHE_DIR'])", env, tmp_path)
    assert out.stdout.strip() == str(tmp_path / "mine")
    assert not (tmp_path / "xdg").exists()


def test_unwritable_cache_dir_keeps_numba_default(tmp_path):
    blocker = tmp_path / "xdg"
    blocker.write_text("a file where the cache directory would go")
    env = dict(_base_env(), XDG_CACHE_HOME=str(blocker))
    out = _python("import os, bajadyn; print(os.environ.get('NUMBA_CACHE_DIR'))", env, tmp_path)
    assert out.stdout.strip() == "None"


def test_message_only_when_cold(tmp_path):
    """A cached kernel in a throw-away module: the first process announces
    and compiles, the second finds the cache and says nothing."""
    (tmp_path / "tiny_kernel.py").write_text(textwrap.dedent("""
        from numba import njit

        @njit(cache=True)
        def twice(x):
            return 2.0 * x
        """))
    env = dict(_base_env(), XDG_CACHE_HOME=str(tmp_path / "xdg"))
    code = """
        import bajadyn
        from bajadyn.jit_cache import announce_compile, is_cached
        import tiny_kernel
        print(announce_compile(tiny_kernel.twice, what="tiny"))
        assert tiny_kernel.twice(1.5) == 3.0
        print(is_cached(tiny_kernel.twice))
        """
    cold = _python(code, env, tmp_path)
    assert cold.stdout.split() == ["True", "True"]
    assert "compiling tiny, once per installation" in cold.stderr
    warm = _python(code, env, tmp_path)
    assert warm.stdout.split() == ["False", "True"]
    assert "compiling" not in warm.stderr


def test_struct_refs_share_the_arrays_and_are_cached_across_processes(tmp_path):
    """bajadyn.occupant.refs: a named tuple becomes one struct reference per
    tuple object whose fields are the tuple's arrays (a kernel's write is
    seen through the tuple), a Python entry converts and calls, and a kernel
    taking the struct is loaded from the cache by the next process (its
    signature pickles and matches)."""
    (tmp_path / "tiny_struct.py").write_text(textwrap.dedent("""
        from collections import namedtuple
        from numba import njit
        from bajadyn.occupant.refs import entry

        Pair = namedtuple("Pair", "n a b")

        @njit(cache=True)
        def _dot_and_mark(p, scale):
            s = 0.0
            for i in range(p.n):
                s += p.a[i] * p.b[i, 1]
            p.a[0] = -1.0
            return scale * s

        dot_and_mark = entry(_dot_and_mark)
        """))
    env = dict(_base_env(), XDG_CACHE_HOME=str(tmp_path / "xdg"))
    code = """
        import numpy as np
        import bajadyn
        from bajadyn.jit_cache import is_cached
        from bajadyn.occupant.refs import as_ref
        import tiny_struct as t
        p = t.Pair(3, np.array([1.0, 2.0, 3.0]), np.arange(6.0).reshape(3, 2))
        assert as_ref(p) is as_ref(p)
        assert as_ref(p) is not as_ref(p._replace(n=2))
        assert t.dot_and_mark(p, 2.0) == 2.0 * (1 * 1 + 2 * 3 + 3 * 5)
        assert p.a[0] == -1.0                       # the struct holds the tuple's array
        assert t.dot_and_mark(p._replace(n=1), 1.0) == -1.0
        print(is_cached(t.dot_and_mark), sum(t._dot_and_mark.stats.cache_hits.values()))
        """
    assert _python(code, env, tmp_path).stdout.split() == ["True", "0"]
    assert _python(code, env, tmp_path).stdout.split() == ["True", "1"]


@pytest.mark.slow
def test_coupled_kernels_lower_no_array_valued_slice_assignment(tmp_path):
    """No kernel of the README's coupled command assigns an array to a
    slice or row (``a[i] = v``): numba lowers that through
    ``fancy_setslice``, which compiles its shape-mismatch message (unicode
    formatting kernels; 45 of 176 compiles of the cold start before the
    kernels copied elementwise, docs/occupant.md).  A full cold compile in a
    subprocess with an empty cache, ``fancy_setslice`` wrapped to record
    what it lowers with an array source."""
    code = f"""
        import os
        os.environ["NUMBA_CACHE_DIR"] = {str(tmp_path / "cache")!r}
        import bajadyn
        import numba.np.arrayobj as ao
        from numba.core import types
        from bajadyn.cli import main
        orig = ao.fancy_setslice
        found = []
        def recording(context, builder, sig, args, index_types, indices):
            if isinstance(sig.args[2], types.Buffer):
                found.append(f"{{builder.function.name[:80]}} {{sig.args}}")
            return orig(context, builder, sig, args, index_types, indices)
        ao.fancy_setslice = recording
        main(["-q", "run", {str(ROOT / "decks/baja-car/coupled.dat")!r},
              {str(ROOT / "decks/baja-car/driver.ain")!r}, "--end-time", "1e-6",
              "-o", {str(tmp_path / "c.h5")!r}, "--no-progress"], standalone_mode=False)
        with open({str(tmp_path / "found.txt")!r}, "w") as fh:
            fh.write("\\n".join(found))
        """
    env = dict(_base_env(), PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=env,
                          capture_output=True, text=True, cwd=tmp_path, timeout=1800)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (tmp_path / "c.h5").exists()
    found = (tmp_path / "found.txt").read_text()
    assert found == "", "array-valued slice assignments lowered in:\n" + found
