"""The C compiler of the package: found once, identified, one set of flags, atomic builds.

Both C products of hfcosim are built here: the FMUs of ``fmus/`` (:mod:`hfcosim.fmu.build`,
which zips the library into an ``.fmu``) and the compiled control kernels
(:mod:`hfcosim.control._kernel`, which loads the library with ctypes).

- :func:`find_compiler` locates the compiler (``$CC``, the compiler Python was built
  with, ``cc``, ``gcc``, ``clang``) or raises :class:`CompilerNotFoundError`;
- :func:`identity` is the compiler command and the first line of its ``--version``
  (asked once per process), for the hashes that name cached builds;
- :data:`CFLAGS` are the flags of every build (warnings are errors);
- :func:`compile_shared_library` compiles C sources into a shared library, written to a
  temporary file beside the target and moved into place, so that no reader ever sees a
  half-written library;
- :func:`cached_library` names a library in a cache folder by a hash of its sources, the
  flags and the compiler, and builds it only when it is missing.

Imports only the standard library and :mod:`hfcosim.errors`.
"""

from __future__ import annotations

import functools
import hashlib
import os
import platform
import shlex
import shutil
import subprocess
import sysconfig
import tempfile
from collections.abc import Sequence
from pathlib import Path

from ..errors import CompilerNotFoundError

__all__ = [
    "CFLAGS",
    "LIBRARIES",
    "CompilerNotFoundError",
    "find_compiler",
    "identity",
    "library_suffix",
    "compile_command",
    "compile_shared_library",
    "cached_library",
    "cached_kernel",
]

#: Compiler flags of every build (FMUs and kernels): C99, optimised, warnings are errors.
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-Wall", "-Wextra", "-Werror")

#: Libraries every build links (libm).
LIBRARIES = ("-lm",)

_CANDIDATES = ("cc", "gcc", "clang")
_NO_COMPILER_MESSAGE = (
    "no C compiler found (looked for $CC, cc, gcc, clang): install one, e.g. "
    "`apt-get install gcc` on Debian/Ubuntu, Xcode command line tools on macOS, or set CC"
)


def find_compiler() -> list[str]:
    """Locate the C compiler.

    The candidates are tried in order: ``$CC`` (may contain arguments, e.g.
    ``"ccache gcc"``), the compiler Python was built with (``sysconfig`` ``CC``),
    then ``cc``, ``gcc`` and ``clang`` on ``PATH``.

    Returns
    -------
    list of str
        The compiler command: absolute path of the executable, then its arguments.

    Raises
    ------
    CompilerNotFoundError
        If no candidate resolves to an executable.
    """
    candidates = [os.environ.get("CC"), sysconfig.get_config_var("CC"), *_CANDIDATES]
    for candidate in candidates:
        command = shlex.split(candidate) if candidate else []
        executable = shutil.which(command[0]) if command else None
        if executable:
            return [executable, *command[1:]]
    raise CompilerNotFoundError(_NO_COMPILER_MESSAGE)


@functools.lru_cache(maxsize=None)
def _identity(compiler: tuple[str, ...]) -> str:
    try:
        result = subprocess.run(
            [*compiler, "--version"], capture_output=True, text=True, timeout=60, check=False
        )
    except OSError as error:
        raise CompilerNotFoundError(f"{_NO_COMPILER_MESSAGE} ({compiler[0]}: {error})") from error
    lines = (result.stdout or result.stderr).splitlines()
    return " ".join(compiler) + "\n" + (lines[0] if lines else "")


def identity(compiler: Sequence[str]) -> str:
    """The compiler command and the first line of its ``--version`` output.

    Asked once per compiler command and process (every cached-build lookup hashes it).

    Raises
    ------
    CompilerNotFoundError
        If the compiler cannot be run.
    """
    return _identity(tuple(compiler))


def library_suffix() -> str:
    """File suffix of a shared library on this platform (``.so``, ``.dylib``, ``.dll``)."""
    return {"Darwin": ".dylib", "Windows": ".dll"}.get(platform.system(), ".so")


def compile_command(compiler: Sequence[str], sources: Sequence[str | Path], output: str | Path,
                    include_dirs: Sequence[str | Path] = (), defines: Sequence[str] = (),
                    flags: Sequence[str] | None = None) -> list[str]:
    """The command line that compiles ``sources`` into the shared library ``output``.

    ``flags`` defaults to :data:`CFLAGS` as it is when called; ``defines`` are
    ``NAME=value`` strings (``-D``); :data:`LIBRARIES` are linked last.
    """
    return [
        *compiler,
        *(CFLAGS if flags is None else flags),
        *(f"-I{folder}" for folder in include_dirs),
        *(f"-D{define}" for define in defines),
        "-o",
        str(output),
        *(str(source) for source in sources),
        *LIBRARIES,
    ]


def compile_shared_library(sources: Sequence[str | Path], target: str | Path, *,
                           include_dirs: Sequence[str | Path] = (), defines: Sequence[str] = (),
                           compiler: Sequence[str] | None = None,
                           timeout: float = 600.0) -> subprocess.CompletedProcess:
    """Compile C ``sources`` into the shared library ``target``, atomically.

    The compiler writes a temporary file in the folder of ``target`` (created if needed),
    which is moved onto ``target`` only when the compiler succeeds; on failure no file is
    left behind.

    Parameters
    ----------
    sources : sequence of paths
        C files, compiled and linked in this order.
    target : path
        The library to write.
    include_dirs, defines
        ``-I`` folders and ``-D`` definitions (``NAME=value``).
    compiler : list of str, optional
        The compiler command; default :func:`find_compiler`.
    timeout : float
        Seconds before the compiler is stopped (``subprocess.TimeoutExpired``).

    Returns
    -------
    subprocess.CompletedProcess
        The compiler's run (``returncode``, ``stdout``, ``stderr``): ``target`` exists
        exactly when ``returncode == 0``.

    Raises
    ------
    CompilerNotFoundError
        If no compiler is given and none is found.
    OSError
        If the compiler cannot be run.
    """
    command_prefix = find_compiler() if compiler is None else list(compiler)
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    handle, partial = tempfile.mkstemp(prefix=f".{target.stem}-", suffix=".part",
                                       dir=target.parent)
    os.close(handle)
    try:
        command = compile_command(command_prefix, sources, partial, include_dirs, defines)
        result = subprocess.run(command, capture_output=True, text=True, timeout=timeout,
                                check=False)
        if result.returncode == 0:
            os.chmod(partial, 0o755)  # mkstemp creates it private
            os.replace(partial, target)
        return result
    finally:
        Path(partial).unlink(missing_ok=True)


def cached_library(stem: str, sources: Sequence[str | Path], cache: str | Path, *,
                   include_dirs: Sequence[str | Path] = (), defines: Sequence[str] = (),
                   timeout: float = 600.0) -> Path | None:
    """The shared library of ``sources`` in ``cache``, compiled if it is not there yet.

    Its name is ``<stem>-<hash16><suffix>`` with the hash over the sources' contents, the
    flags, the definitions, the compiler identity and the machine, so that any change
    gives a new file and a stale library is never loaded.

    Returns
    -------
    pathlib.Path or None
        The library, or ``None`` when the compiler rejected the sources.

    Raises
    ------
    CompilerNotFoundError
        If no C compiler is found.
    OSError, subprocess.SubprocessError
        If the compiler cannot be run or times out.
    """
    compiler = find_compiler()
    digest = hashlib.sha256()
    for source in sources:
        digest.update(Path(source).read_bytes() + b"\0")
    digest.update("\0".join((*CFLAGS, *LIBRARIES, *defines, platform.machine())).encode())
    digest.update(identity(compiler).encode())
    target = Path(cache) / f"{stem}-{digest.hexdigest()[:16]}{library_suffix()}"
    if not target.is_file():
        result = compile_shared_library(sources, target, include_dirs=include_dirs,
                                        defines=defines, compiler=compiler, timeout=timeout)
        if result.returncode != 0:
            return None
    return target


def cached_kernel(stem: str, source: str | Path) -> Path | None:
    """A compiled step's library (the controllers' and estimators' kernels): :func:`cached_library`
    of ``source`` in the kernels' folder beside the FMU cache, five minutes to compile."""
    from .build import cache_dir
    return cached_library(stem, [source], cache_dir().parent / "kernels", timeout=300)
