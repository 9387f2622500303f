"""Optional C code generation of the NLP's derivative functions, compiled once and cached on disk.

CasADi evaluates its functions in a virtual machine; the same functions as compiled C run several times
faster, and loading a compiled library skips building the symbolic Jacobian and Hessian altogether (most
of the build time of an articulated NLP). The library is keyed by a hash of the serialized NLP (its
structure *and* its numbers: samples, masses, targets), so a re-solve of the same problem, or a sweep
over initial guesses, pays the compiler once.

Articulated NLPs on the stage-by-stage path (``transcription.stagewise``) compile only the two small stage
functions (the Jacobian of one sample's Newtonian residual and the Hessian of its Lagrangian,
``compiled_function``): gcc runs once per figure and step h instead of once per NLP, and they evaluate
several times faster than in CasADi's virtual machine; every other row stays in CasADi
(docs/decisions/014-solver-derivatives-and-compilation.md).

The plugin reads the functions it needs (``nlp_f``, ``nlp_g``, ``nlp_grad_f``, ``nlp_jac_g``,
``nlp_hess_l``) from the library by name (``casadi.nlpsol(name, plugin, "lib.so", opts)``).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

CC = os.environ.get("CC", "gcc")
EXPAND_MAX_INSTRUCTIONS = 10_000
CFLAGS = ["-O1", "-fPIC", "-shared"]  # -O1: most of -O2's speed at a fraction of its compile time
# Expanded (SX) NLPs above EXPAND_MAX_INSTRUCTIONS dynamics instructions are compiled as MX (loops over stage
# functions): gcc's time grows with the expanded straight-line code (docs/decisions/014-solver-derivatives-and-compilation.md).


def cache_dir() -> Path:
    """Where compiled NLPs live: $SPACETIME_CACHE, else ~/.cache/spacetime/nlp."""
    root = os.environ.get("SPACETIME_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "spacetime" / "nlp"


def available() -> bool:
    return shutil.which(CC) is not None


def _digest(f: ca.Function, tag: str) -> str:
    """A hash of ``f``'s serialization, the CasADi version, the compiler flags and ``tag``."""
    ser = f.serialize()
    h = hashlib.sha256(ser.encode() if isinstance(ser, str) else ser)
    h.update(f"{tag}|{ca.__version__}|{' '.join(CFLAGS)}".encode())
    return h.hexdigest()[:24]


def key_of(nlp: dict, plugin: str, expand: bool) -> str:
    """A hash of everything the generated code depends on."""
    return _digest(ca.Function("nlp", [nlp["x"]], [nlp["f"], nlp["g"]]), f"{plugin}|{expand}")


def compiled_solver(name: str, plugin: str, nlp: dict, opts: dict) -> tuple[ca.Function, bool, Path]:
    """An nlpsol reading its functions from a compiled library; builds and compiles it on a cache miss.

    Returns (solver, cache_hit, library path)."""
    expand = bool(opts.get("expand", False))
    lib = cache_dir() / f"{key_of(nlp, plugin, expand)}.so"
    plain = {k: v for k, v in opts.items() if k != "expand"}
    if lib.exists():
        return ca.nlpsol(name, plugin, str(lib), plain), True, lib
    prob = {"x": nlp["x"], "f": nlp["f"], "g": nlp["g"]}
    solver = ca.nlpsol(name, plugin, prob, opts)
    _compile_into(lib, solver.generate_dependencies)
    return ca.nlpsol(name, plugin, str(lib), plain), False, lib


def _compile_into(lib: Path, generate) -> None:
    """Run ``generate("code.c")`` in a scratch directory beside ``lib``, compile the C with gcc and move the
    library into place atomically (a concurrent reader sees the whole library or none)."""
    lib.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
        with contextlib.chdir(tmp):  # CasADi writes the C file into the working directory
            generate("code.c")
        out = Path(tmp) / "code.so"
        subprocess.run([CC, *CFLAGS, str(Path(tmp) / "code.c"), "-o", str(out), "-lm"], check=True,
                       capture_output=True)
        os.replace(out, lib)


def compiled_function(f: ca.Function) -> tuple[ca.Function, bool, Path]:
    """``f`` as compiled C, loaded from the cache (keyed by a hash of its serialization), compiling it on a
    miss. Returns (function, cache_hit, library path)."""
    lib = cache_dir() / f"fn-{f.name()}-{_digest(f, 'fn')}.so"
    hit = lib.exists()
    if not hit:
        def generate(c_file: str) -> None:
            cg = ca.CodeGenerator(c_file)
            cg.add(f)
            cg.generate()

        _compile_into(lib, generate)
    return ca.external(f.name(), str(lib)), hit, lib
