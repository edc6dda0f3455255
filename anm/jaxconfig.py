"""JAX's settings for anm, applied once, before any array is made: float64 everywhere, and
the persistent compilation cache, so that a fresh process reuses the kernels an earlier one
compiled (`anm continue` on a system it has run before skips most of its compilation).

The cache lives in ``$ANM_JAX_CACHE_DIR``, else ``$XDG_CACHE_HOME/anm/jax`` (``~/.cache/anm/jax``), in a
folder per setting of ``XLA_FLAGS``;
``ANM_JAX_CACHE=0`` turns it off; a cache directory the user gave JAX itself
(``JAX_COMPILATION_CACHE_DIR``) is left as it is.  Every kernel is written
(:data:`MIN_COMPILE_SECONDS` 0: reading even the small ones back is faster than compiling
them; with 0.1 s the second `anm continue systems/duffing.yaml` took 3.98 s against 3.69 s,
``benchmarks/bench_cold.py``).
"""

from __future__ import annotations

import hashlib
import os

import jax

jax.config.update("jax_enable_x64", True)

#: compilations shorter than this are not cached (0: all are)
MIN_COMPILE_SECONDS = 0.0


def cache_dir() -> str | None:
    """Where compiled kernels are kept (None: not kept): one folder per setting of XLA_FLAGS,
    which JAX's cache key does not include (kernels compiled for one thread, as in the test
    suite's workers, would otherwise be reused by a run with the default threads, 20-40 %
    slower at H = 100)."""
    if os.environ.get("ANM_JAX_CACHE", "1").strip().lower() in ("0", "off", "false", "no"):
        return None
    path = os.environ.get("ANM_JAX_CACHE_DIR")
    if not path:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join("~", ".cache")
        path = os.path.join(base, "anm", "jax")
    flags = os.environ.get("XLA_FLAGS", "").strip()
    key = hashlib.sha1(flags.encode()).hexdigest()[:12] if flags else "default"
    return os.path.join(os.path.expanduser(path), key)


def _configure() -> None:
    if os.environ.get("JAX_COMPILATION_CACHE_DIR") or jax.config.jax_compilation_cache_dir:
        return
    path = cache_dir()
    if path is None:
        return
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:         # a read-only home: compile every time, as before
        return
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_SECONDS)


_configure()
