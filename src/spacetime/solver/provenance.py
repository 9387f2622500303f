"""What a Motion records so that it can be reproduced: the software and the machine (``provenance``) and
every formulation choice the solver made on its own (``formulation``; docs/motion-format.md).

Measured on this code (CasADi 3.8.2 with its bundled IPOPT 3.14.19, MUMPS and OpenBLAS 0.3.24; numpy 2.4
with scipy-openblas 0.3.31), a scene's motion is the same bit for bit whatever the number of BLAS or
OpenMP threads (OPENBLAS_NUM_THREADS, OMP_NUM_THREADS 1, 2 or 4), whatever the load of the machine, and in
a fresh process or after other solves (tests/test_reproducible.py). Nothing is pinned for that: CasADi's
OpenBLAS is built for one fixed kernel (CORE2) and gave the same bits at every thread count tried, MUMPS
runs sequentially, and IPOPT has no time-dependent option set. What does change the bits is the CPU
kernel numpy's OpenBLAS picks at import (it is built for every architecture and picks the host's): the
force guess (a least-squares solve per sample, ``Transcription.force_guess``) and the bases' fits go
through it, and its last bits are enough for a sensitive solve to end on another local optimum (the
Luxo jump on 41 samples, ``multistart=False``: 2.287453 with numpy's Haswell kernel,
2.376270 with OPENBLAS_CORETYPE=Nehalem on the same machine). So ``provenance["threads"]["blas"]`` records each
loaded OpenBLAS's kernel, and to reproduce a motion on another machine set OPENBLAS_CORETYPE to the
recorded numpy kernel before Python starts.
"""

from __future__ import annotations

import ctypes
import os
import platform
import sys
from typing import Any

THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_CORETYPE",
                    "OMP_DYNAMIC")

_STATIC: dict[str, Any] = {}  # versions: read once per process (they cannot change in it)


def provenance() -> dict[str, Any]:
    """The versions of Spacetime, CasADi, IPOPT (CasADi's bundled one), MuJoCo, numpy, SciPy and Python,
    the platform, and the thread settings now in force (the environment variables and each loaded
    OpenBLAS's kernel and thread count). A version that cannot be read is None."""
    if not _STATIC:
        _STATIC.update(_versions())
    out = dict(_STATIC)
    out["threads"] = threads()
    return out


def threads() -> dict[str, Any]:
    """The thread settings of this process: the environment variables (None where unset), the CPU count
    and, per loaded OpenBLAS (CasADi's, numpy's), its file, configuration, kernel and thread count."""
    return {"env": {k: os.environ.get(k) for k in THREAD_VARIABLES}, "cpu_count": os.cpu_count(),
            "blas": _openblas_libraries()}


def _versions() -> dict[str, Any]:
    import casadi as ca
    import numpy as np

    from .. import __version__

    out: dict[str, Any] = {"spacetime": __version__, "casadi": ca.__version__, "ipopt": _ipopt_version(),
                           "mujoco": _module_version("mujoco"), "numpy": np.__version__,
                           "scipy": _module_version("scipy"), "python": platform.python_version(),
                           "python_implementation": platform.python_implementation(),
                           "platform": platform.platform(), "machine": platform.machine()}
    return out


def _module_version(name: str) -> str | None:
    """A module's version, without importing it (MuJoCo's import alone costs 0.3 s of a particle's solve):
    the loaded module's ``__version__``, else the installed distribution's, else None."""
    import sys

    if name in sys.modules:
        return str(getattr(sys.modules[name], "__version__", None))
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(name)
    except PackageNotFoundError:
        return None


def _ipopt_version() -> str | None:
    """The version of the IPOPT library CasADi's ipopt plugin loads (``GetIpoptVersion`` of its libipopt)."""
    try:
        import casadi as ca

        lib = ctypes.CDLL(_find_in(os.path.dirname(ca.__file__), "libipopt"))
        v = [ctypes.c_int() for _ in range(3)]
        lib.GetIpoptVersion(*(ctypes.byref(x) for x in v))
        return ".".join(str(x.value) for x in v)
    except (OSError, AttributeError, FileNotFoundError):
        return None


def _find_in(folder: str, stem: str) -> str:
    names = sorted(f for f in os.listdir(folder) if f.startswith(stem + ".") and (".so" in f or f.endswith(".dylib")
                                                                                   or f.endswith(".dll")))
    if not names:
        raise FileNotFoundError(stem)
    return os.path.join(folder, names[0])


# The C entry points of OpenBLAS, by build: plain, and scipy-openblas's (numpy's wheels) with 64-bit integers.
_PREFIXES = (("openblas_", ""), ("scipy_openblas_", "64_"), ("scipy_openblas_", ""))


_BLAS: dict[str, dict[str, Any] | None] = {}  # path -> its fixed facts and thread-count getter (None: no OpenBLAS)


def _openblas_libraries() -> list[dict[str, Any]]:
    """Each OpenBLAS loaded in this process (found in /proc/self/maps; none listed where that does not exist)."""
    out = []
    for path in _loaded_libraries():
        if path not in _BLAS:
            _BLAS[path] = _openblas_at(path)
        found = _BLAS[path]
        if found is not None:
            nthreads = found["get_threads"]
            out.append({"library": found["library"], "config": found["config"], "kernel": found["kernel"],
                        "threads": int(nthreads()) if nthreads is not None else None})
    return out


def _openblas_at(path: str) -> dict[str, Any] | None:
    try:
        lib = ctypes.CDLL(path)
    except OSError:
        return None
    for pre, post in _PREFIXES:
        get_config = getattr(lib, f"{pre}get_config{post}", None)
        if get_config is None:
            continue
        get_config.restype = ctypes.c_char_p
        corename = getattr(lib, f"{pre}get_corename{post}", None)
        if corename is not None:
            corename.restype = ctypes.c_char_p
        return {"library": os.path.basename(path), "config": get_config().decode(errors="replace").strip(),
                "kernel": corename().decode(errors="replace") if corename is not None else None,
                "get_threads": getattr(lib, f"{pre}get_num_threads{post}", None)}
    return None


_SCANNED: list = [None, []]  # (len(sys.modules) at the last scan, its paths)


def _loaded_libraries() -> list[str]:
    """The loaded shared libraries whose file name says OpenBLAS. Reading /proc/self/maps takes milliseconds
    (a solve records its provenance once per CompiledProblem solve), so it is read again only once Python has
    imported more modules (how a library gets loaded: scipy.linalg brings SciPy's OpenBLAS)."""
    if _SCANNED[0] != len(sys.modules):
        _SCANNED[:] = [len(sys.modules), _scan_maps()]
    return _SCANNED[1]


def _scan_maps() -> list[str]:
    try:
        with open("/proc/self/maps") as f:
            paths = {line[line.index("/"):].strip() for line in f if "openblas" in line.lower() and "/" in line}
    except OSError:
        return []
    return sorted(p for p in paths if "openblas" in os.path.basename(p).lower() and ".so" in os.path.basename(p))
