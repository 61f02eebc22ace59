"""Compiled element functions: C code generation, an on-disk cache of shared libraries, and the
fallback to casadi's virtual machine.

A set of small SX functions (the element derivatives of :mod:`biped_opt.ocp.structured`) is
written as C, compiled with the system C compiler into a shared library and kept in the cache
folder under the sha256 of the functions' serialized expressions, the casadi version, the
compiler and its flags.  Each library has a manifest with the sha256 of its bytes; a library
whose manifest is missing, stale or does not match is deleted and built again, so a damaged
file is never loaded.  Without a C compiler (or with ``BIPED_OPT_COMPILE=0``, see
:attr:`biped_opt.ocp.SolverOptions.compiler`) nothing is compiled and the functions run in
casadi's virtual machine.

The build can run in the background (a separate process): the solve goes on with the virtual
machine and the library is used as soon as it is in the cache (by the next solver made, in this
process or another).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca

__all__ = [
    "CC_ENV",
    "COMPILE_ENV",
    "FLAGS",
    "build_library",
    "clear_compiled_libraries",
    "compiled_cache_dir",
    "compiler",
    "find_compiler",
    "library_key",
    "load_library",
    "request_library",
]

CC_ENV = "BIPED_OPT_CC"
"""Environment variable naming the C compiler (default: ``cc``, else ``gcc``, from PATH)."""

COMPILE_ENV = "BIPED_OPT_COMPILE"
"""Set to ``0`` to never compile (the element functions then run in the virtual machine)."""

FLAGS = ("-O1", "-fPIC", "-shared", "-w")
"""Compiler flags.  Measured on the rigid walk's element functions (8 MB of C): -O1 compiles
in about 50 s and evaluates the Hessian in 3.3 ms (virtual machine: 19 ms); -O0 compiles in
17 s and needs 11 ms."""

_STALE_BUILD_S = 900.0


def find_compiler(name: str | None = None) -> str | None:
    """Path of the C compiler ``name`` (default ``cc``, else ``gcc``) on PATH, or None."""
    if name:
        return shutil.which(name)
    return shutil.which("cc") or shutil.which("gcc")


def compiler() -> str | None:
    """Path of the C compiler named by the environment (``$BIPED_OPT_CC``, else ``cc``, else
    ``gcc``), or None when there is none or ``$BIPED_OPT_COMPILE`` is ``0``."""
    if os.environ.get(COMPILE_ENV, "").strip() == "0":
        return None
    return find_compiler(os.environ.get(CC_ENV, "").strip() or None)


def compiled_cache_dir() -> Path:
    """Folder of the compiled libraries: ``$BIPED_OPT_CACHE/compiled`` when that variable is
    set, else ``$XDG_CACHE_HOME/biped_opt/compiled`` (default ``~/.cache``)."""
    env = os.environ.get("BIPED_OPT_CACHE", "").strip()
    if env:
        return Path(env).expanduser() / "compiled"
    base = os.environ.get("XDG_CACHE_HOME", "").strip() or "~/.cache"
    return Path(base).expanduser() / "biped_opt" / "compiled"


def library_key(functions: list[ca.Function], cc: str) -> str:
    """sha256 of the functions' expressions, the casadi version, the compiler and flags."""
    h = hashlib.sha256(f"{ca.__version__}|{Path(cc).name}|{' '.join(FLAGS)}".encode())
    for fn in functions:
        h.update(fn.name().encode())
        h.update(fn.serialize().encode())
    return h.hexdigest()


def _paths(folder: Path, key: str) -> tuple[Path, Path]:
    return folder / f"{key}.so", folder / f"{key}.json"


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def load_library(
    functions: list[ca.Function], folder: Path | None = None, cc: str | None = None
) -> dict[str, ca.Function] | None:
    """The compiled versions of ``functions`` by name from the cache, or None (no compiler, not
    built yet, or a damaged / stale entry, which is then removed).  ``cc``: the compiler's
    path (default :func:`compiler`)."""
    cc = cc or compiler()
    if cc is None:
        return None
    folder = folder or compiled_cache_dir()
    lib, manifest = _paths(folder, library_key(functions, cc))
    if not lib.exists() and not manifest.exists():
        return None
    try:
        meta = json.loads(manifest.read_text())
        names = [fn.name() for fn in functions]
        ok = (
            meta.get("casadi") == ca.__version__
            and meta.get("functions") == names
            and meta.get("sha256") == _sha256(lib)
        )
        if ok:
            return {n: ca.external(n, str(lib)) for n in names}
    except (OSError, ValueError, RuntimeError):
        pass
    for path in (lib, manifest):  # damaged or stale: remove, so that it is built again
        path.unlink(missing_ok=True)
    return None


def build_library(c_file: Path, lib: Path, manifest: Path, cc: str, names: list[str]) -> None:
    """Compile ``c_file`` into ``lib`` and write its ``manifest`` (both atomically)."""
    tmp = lib.with_name(f".{lib.name}.{os.getpid()}.tmp")
    subprocess.run([cc, *FLAGS, str(c_file), "-o", str(tmp)], check=True)
    meta = {"casadi": ca.__version__, "functions": names, "sha256": _sha256(tmp)}
    tmp_m = manifest.with_name(f".{manifest.name}.{os.getpid()}.tmp")
    tmp_m.write_text(json.dumps(meta))
    os.replace(tmp, lib)
    os.replace(tmp_m, manifest)


def request_library(
    functions: list[ca.Function], wait: bool, folder: Path | None = None, cc: str | None = None
) -> dict[str, ca.Function] | None:
    """The compiled functions: from the cache, else built now (``wait``) or in a background
    process (returns None; a later call finds the library).  None without a compiler.
    ``cc``: the compiler's path (default :func:`compiler`)."""
    cc = cc or compiler()
    found = load_library(functions, folder, cc)
    if found is not None or cc is None:
        return found
    folder = folder or compiled_cache_dir()
    key = library_key(functions, cc)
    lib, manifest = _paths(folder, key)
    lock = folder / f"{key}.building"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        if lock.exists() and time.time() - lock.stat().st_mtime < _STALE_BUILD_S and not wait:
            return None  # another process builds it
        lock.touch()
        c_dir = Path(tempfile.mkdtemp(prefix="biped_opt_cg_"))
        c_file = c_dir / f"lib_{key[:16]}.c"
        gen = ca.CodeGenerator(c_file.name, {"with_header": False})
        for fn in functions:
            gen.add(fn)
        gen.generate(str(c_dir) + os.sep)
        args = [str(c_file), str(lib), str(manifest), cc, str(lock), *[f.name() for f in functions]]
        cmd = [sys.executable, "-m", "biped_opt.ocp.codegen", *args]
        if not wait:
            subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            return None
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except (OSError, subprocess.CalledProcessError):
        return None  # no cache folder or the compiler failed: the virtual machine
    return load_library(functions, folder, cc)


def clear_compiled_libraries(folder: Path | None = None) -> int:
    """Delete the compiled libraries, their manifests and build locks in ``folder`` (default
    :func:`compiled_cache_dir`); returns how many files were removed.  Solvers made before
    keep the libraries they loaded (see :func:`biped_opt.ocp.clear_solver_cache`)."""
    folder = Path(folder) if folder is not None else compiled_cache_dir()
    removed = 0
    for pattern in ("*.so", "*.json", "*.building"):
        for path in folder.glob(pattern):
            path.unlink(missing_ok=True)
            removed += 1
    return removed


def _main(argv: list[str]) -> int:
    c_file, lib, manifest, cc, lock, *names = argv
    try:
        build_library(Path(c_file), Path(lib), Path(manifest), cc, names)
    finally:
        shutil.rmtree(Path(c_file).parent, ignore_errors=True)
        Path(lock).unlink(missing_ok=True)
    return 0


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
