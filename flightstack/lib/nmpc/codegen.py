"""CasADi -> C -> shared library, compiled with the system compiler at first use and cached.

Cache: $M4_CACHE_DIR or ~/.cache/m4-flightstack, one file per hash of (model, options,
sources, compiler). Builds go to a temporary name and are renamed into place, so parallel
processes never load a half-written library. No compiler -> `None`, and callers fall back to
CasADi's virtual machine (and say so in their `backend` attribute).
"""
from __future__ import annotations

import hashlib
import logging
import os
import platform
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

log = logging.getLogger(__name__)

BASE_CFLAGS = ("-fPIC", "-std=gnu99")
# Generated derivative code is huge and flat: -O1 compiles 5x faster than -O2, runs as fast.
GENERATED_CFLAGS = ("-O1",)
# Hand-written dense kernels vectorise with -O3 -march=native.
KERNEL_CFLAGS = ("-O3", "-march=native", "-fno-math-errno", "-fno-trapping-math", "-fassociative-math",
                 "-fno-signed-zeros")


def cache_dir() -> Path:
    d = os.environ.get("M4_CACHE_DIR") or os.path.join(os.path.expanduser("~"), ".cache", "m4-flightstack")
    p = Path(d)
    p.mkdir(parents=True, exist_ok=True)
    return p


def find_compiler() -> str | None:
    """$CC if set (an empty CC disables compiling), else gcc, else cc."""
    cc = os.environ.get("CC")
    if cc is not None:
        return shutil.which(cc) if cc else None
    return shutil.which("gcc") or shutil.which("cc")


def casadi_dir() -> Path:
    return Path(ca.__file__).resolve().parent


def _compiler_id(cc: str) -> str:
    try:
        out = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=20).stdout
    except (OSError, subprocess.SubprocessError):
        out = ""
    return out.splitlines()[0] if out else cc


def cache_key(*parts: str) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(p.encode())
        h.update(b"\0")
    h.update(ca.__version__.encode())
    return h.hexdigest()[:20]


def generate(functions: list[ca.Function], name: str, directory: Path) -> Path:
    """Write one C file holding `functions` (CasADi codegen) into directory/name.c."""
    cg = ca.CodeGenerator(f"{name}.c", {"with_header": False, "casadi_real": "double"})
    for f in functions:
        cg.add(f)
    cg.generate(str(directory) + os.sep)
    return directory / f"{name}.c"


def _cpu_id() -> str:
    """Objects built with -march=native only run on this CPU model: key the cache on it."""
    try:
        with open("/proc/cpuinfo") as f:
            lines = [ln for ln in f if ln.startswith(("model name", "flags"))][:2]
        return hashlib.sha256("".join(lines).encode()).hexdigest()[:12]
    except OSError:
        return platform.machine()


def build_shared(key: str, stem: str, write_sources, units: list[tuple[str, tuple[str, ...]]],
                 link_flags: tuple[str, ...] = (), cc: str | None = None) -> Path | None:
    """Return the cached library cache_dir()/stem-key.so, building it on a miss.

    write_sources(tmpdir) writes the C files; units lists (file, compile flags) to compile
    and link together. None when no compiler is available or the build fails (logged)."""
    cc = cc or find_compiler()
    if cc is None:
        log.warning("no C compiler found: NMPC derivatives run in CasADi's virtual machine")
        return None
    key = cache_key(key, _compiler_id(cc), _cpu_id(), repr(units), repr(link_flags))
    out = cache_dir() / f"{stem}-{key}.so"
    if out.exists():
        return out
    with tempfile.TemporaryDirectory(dir=cache_dir(), prefix=f".build-{stem}-") as tmp:
        tmpdir = Path(tmp)
        write_sources(tmpdir)
        objs = []
        try:
            for src, flags in units:
                obj = tmpdir / (Path(src).stem + ".o")
                cmd = [cc, *BASE_CFLAGS, *flags, "-c", str(tmpdir / src), "-o", str(obj), f"-I{tmpdir}"]
                res = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
                if res.returncode != 0:
                    log.warning("compiling %s failed: %s", src, res.stderr[-2000:])
                    return None
                objs.append(str(obj))
            lib_tmp = tmpdir / f"{stem}.so"
            res = subprocess.run([cc, "-shared", "-o", str(lib_tmp), *objs, *link_flags, "-lm"],
                                 capture_output=True, text=True, timeout=300)
        except (OSError, subprocess.SubprocessError) as e:
            log.warning("building %s failed (%s): falling back", stem, e)
            return None
        if res.returncode != 0:
            log.warning("linking %s failed: %s", stem, res.stderr[-2000:])
            return None
        os.replace(lib_tmp, out)
    return out


def compiled_function(f: ca.Function, key: str, cc: str | None = None) -> tuple[ca.Function, bool]:
    """(function, compiled?): `f` compiled to C and loaded with ca.external, or `f` itself
    (CasADi VM) when there is no compiler."""
    name = f.name()
    if (cc or find_compiler()) is None:
        return f, False

    def write(tmpdir: Path) -> None:
        generate([f], name, tmpdir)

    # keyed on the function itself too: the same name with other contents (its generator
    # changed) must not load a stale library
    body = hashlib.sha256(f.serialize().encode()).hexdigest()[:16]
    lib = build_shared(f"{key}:{name}:{body}", name, write, [(f"{name}.c", GENERATED_CFLAGS)], cc=cc)
    if lib is None:
        return f, False
    return ca.external(name, str(lib)), True
