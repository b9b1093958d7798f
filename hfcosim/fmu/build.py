"""Build the C FMUs in ``fmus/`` into FMI 2.0 ``.fmu`` files, cached by source hash.

Every model folder holds ``config.h``, ``model.c``, ``modelDescription.xml`` and
``README.md``; the shared framework lives in ``common/`` (see ``docs/fmus.md``).
:func:`build` compiles a model with the C compiler alone (no build system) and zips
it into ``cache_dir()/<name>-<hash12>.fmu``, where the hash covers the sources, the
compiler flags and the compiler identity, so an unchanged model is never rebuilt.

The compiler, its identity and the flags are those of :mod:`hfcosim.fmu.compiler`.

Functions print nothing; :func:`build` and :func:`validate` accept an optional
``progress`` callback that receives one human-readable line per model.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import xml.etree.ElementTree as ElementTree
import zipfile
from collections.abc import Callable
from pathlib import Path

import fmpy
from fmpy.validation import validate_fmu

import hfcosim
from hfcosim.fmu import compiler
from hfcosim.errors import FMUBuildError

__all__ = [
    "source_root",
    "list_models",
    "cache_dir",
    "source_hash",
    "build",
    "fmu_path",
    "validate",
]

_COMMON = "common"
_MODEL_FILES = ("config.h", "model.c", "modelDescription.xml", "README.md")
_GUID_PLACEHOLDER = "@GUID@"


def source_root() -> Path:
    """Return the folder that holds the model folders and ``common/``.

    Returns
    -------
    pathlib.Path
        ``hfcosim/_fmu_sources`` in an installed package (the distribution maps
        that package folder to ``fmus/``), else the repository's ``fmus/`` next to
        the ``hfcosim`` package.
    """
    package = Path(hfcosim.__file__).resolve().parent
    installed = package / "_fmu_sources"
    return installed if installed.is_dir() else package.parent / "fmus"


def list_models() -> list[str]:
    """Return the names of the buildable models.

    Returns
    -------
    list of str
        Sorted names of the folders of :func:`source_root` that contain a
        ``modelDescription.xml`` (``common`` excluded); each is a model identifier.
    """
    root = source_root()
    if not root.is_dir():
        return []
    return sorted(
        entry.name
        for entry in root.iterdir()
        if entry.name != _COMMON and (entry / "modelDescription.xml").is_file()
    )


def cache_dir() -> Path:
    """Return the folder where built FMUs are cached (not created here).

    Returns
    -------
    pathlib.Path
        ``$HFCOSIM_FMU_CACHE`` if set, else ``$XDG_CACHE_HOME/hfcosim/fmus``, else
        ``~/.cache/hfcosim/fmus``.
    """
    if os.environ.get("HFCOSIM_FMU_CACHE"):
        return Path(os.environ["HFCOSIM_FMU_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "hfcosim" / "fmus"


def _model_dir(name: str) -> Path:
    """Return the source folder of model ``name``; FMUBuildError if unknown."""
    models = list_models()
    if name not in models:
        raise FMUBuildError(
            f"unknown FMU model {name!r}: known models are {', '.join(models) or '(none)'} "
            f"(in {source_root()})"
        )
    return source_root() / name


def _source_files(name: str) -> list[tuple[str, str, Path]]:
    """Return (folder name, path relative to it, path) of every common/ and model file."""
    files = []
    for folder in (source_root() / _COMMON, _model_dir(name)):
        files += [(folder.name, path.relative_to(folder).as_posix(), path)
                  for path in sorted(folder.rglob("*")) if path.is_file()]
    return files


def source_hash(name: str) -> str:
    """Return the hash that identifies a build of model ``name``.

    Parameters
    ----------
    name : str
        Model name, one of :func:`list_models`.

    Returns
    -------
    str
        Hex SHA-256 over the model's files, the ``common/`` files (relative paths
        and contents), the compiler flags and the compiler identity (command and
        first line of ``--version``).

    Raises
    ------
    FMUBuildError
        If the model is unknown.
    CompilerNotFoundError
        If no C compiler is found.
    """
    digest = hashlib.sha256()
    for folder, relative, path in _source_files(name):
        digest.update(f"{folder}/{relative}\0".encode())
        digest.update(path.read_bytes() + b"\0")
    digest.update(" ".join(compiler.CFLAGS).encode() + b"\0")
    digest.update(compiler.identity(compiler.find_compiler()).encode())
    return digest.hexdigest()


def _compile(name: str, model_dir: Path, output: Path, guid: str) -> None:
    """Compile model ``name`` into the shared library ``output``; FMUBuildError on failure."""
    common = source_root() / _COMMON
    command = compiler.find_compiler()
    sources = [*sorted(common.glob("*.c")), *sorted(model_dir.glob("*.c"))]
    try:
        result = compiler.compile_shared_library(
            sources, output, include_dirs=(common, model_dir),
            defines=(f'MODEL_GUID="{guid}"',), compiler=command)
    except OSError as error:
        raise FMUBuildError(f"building FMU {name!r}: cannot run {command[0]}: {error}") from error
    if result.returncode != 0:
        raise FMUBuildError(
            f"building FMU {name!r} failed: {' '.join(command)} exited with status "
            f"{result.returncode}:\n{(result.stderr or result.stdout).strip()}"
        )


def _model_description(name: str, model_dir: Path, guid: str) -> str:
    """Return modelDescription.xml with the guid filled in, after checking the folder."""
    missing = [file for file in _MODEL_FILES if not (model_dir / file).is_file()]
    if missing:
        raise FMUBuildError(f"{model_dir}: missing {', '.join(missing)} (a model folder needs "
                            f"{', '.join(_MODEL_FILES)})")
    text = (model_dir / "modelDescription.xml").read_text(encoding="utf-8")
    if f'guid="{_GUID_PLACEHOLDER}"' not in text:
        raise FMUBuildError(
            f"{model_dir / 'modelDescription.xml'}: the guid attribute must be "
            f'"{_GUID_PLACEHOLDER}" (the builder fills in the source hash)'
        )
    try:
        root = ElementTree.fromstring(text.encode("utf-8"))
    except ElementTree.ParseError as error:
        raise FMUBuildError(f"{model_dir / 'modelDescription.xml'}: not well-formed XML: "
                            f"{error}") from error
    for interface in ("ModelExchange", "CoSimulation"):
        element = root.find(interface)
        identifier = None if element is None else element.get("modelIdentifier")
        if identifier != name:
            raise FMUBuildError(
                f"{model_dir / 'modelDescription.xml'}: <{interface}> must exist with "
                f'modelIdentifier="{name}" (the folder name), got {identifier!r}'
            )
    return text.replace(f'guid="{_GUID_PLACEHOLDER}"', f'guid="{guid}"')


def _build_one(name: str, force: bool) -> tuple[Path, bool]:
    """Build model ``name`` if needed; return (path, built)."""
    model_dir = _model_dir(name)
    digest = source_hash(name)
    target = cache_dir() / f"{name}-{digest[:12]}.fmu"
    if target.is_file() and not force:
        return target, False
    description = _model_description(name, model_dir, digest)
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"hfcosim-{name}-") as scratch:
        library = Path(scratch) / (name + compiler.library_suffix())
        _compile(name, model_dir, library, digest)
        handle, partial = tempfile.mkstemp(prefix=f".{name}-", suffix=".fmu.part",
                                           dir=target.parent)
        try:
            with os.fdopen(handle, "wb") as stream, \
                    zipfile.ZipFile(stream, "w", zipfile.ZIP_DEFLATED) as archive:
                archive.writestr("modelDescription.xml", description)
                archive.write(library, f"binaries/{fmpy.platform}/{library.name}")
                for _, relative, path in _source_files(name):
                    if path.suffix in (".c", ".h"):
                        archive.write(path, f"sources/{relative}")
                archive.write(model_dir / "README.md", "documentation/README.md")
            os.chmod(partial, 0o644)  # mkstemp creates it private
            os.replace(partial, target)
        except BaseException:
            Path(partial).unlink(missing_ok=True)
            raise
    return target, True


def _names(name: str | None) -> list[str]:
    """Return [name] after checking it, or all models if name is None."""
    if name is None:
        return list_models()
    _model_dir(name)
    return [name]


def build(name: str | None = None, force: bool = False,
          progress: Callable[[str], None] | None = None) -> dict[str, Path]:
    """Build one model or all models into the cache.

    Parameters
    ----------
    name : str or None
        Model to build, one of :func:`list_models`; None builds all.
    force : bool
        Rebuild even if the cached FMU of the current source hash exists.
    progress : callable or None
        Called with one line per model, e.g. ``"TwoLinkArm: built /path.fmu"`` or
        ``"Wall: cached /path.fmu"``.

    Returns
    -------
    dict of str to pathlib.Path
        Path of the ``.fmu`` file per model name.

    Raises
    ------
    FMUBuildError
        If the model is unknown, its sources are inconsistent or compiling fails
        (the message holds the model name and the compiler's error output).
    CompilerNotFoundError
        If no C compiler is found.
    """
    paths = {}
    for model in _names(name):
        paths[model], built = _build_one(model, force)
        if progress is not None:
            progress(f"{model}: {'built' if built else 'cached'} {paths[model]}")
    return paths


def fmu_path(name: str) -> Path:
    """Return the path of the built FMU of model ``name``, building it if needed.

    Parameters
    ----------
    name : str
        Model name, one of :func:`list_models`.

    Returns
    -------
    pathlib.Path
        The cached ``.fmu`` file for the current sources.

    Raises
    ------
    FMUBuildError, CompilerNotFoundError
        As :func:`build`.
    """
    return build(name)[name]


def validate(name: str | None = None,
             progress: Callable[[str], None] | None = None) -> dict[str, list[str]]:
    """Validate built FMUs with ``fmpy.validation.validate_fmu``.

    Parameters
    ----------
    name : str or None
        Model to validate; None validates all. Missing FMUs are built first.
    progress : callable or None
        Called with one line per model, e.g. ``"Wall: valid"`` or
        ``"Wall: 2 problems"``.

    Returns
    -------
    dict of str to list of str
        Problems per model name; an empty list means valid.

    Raises
    ------
    FMUBuildError, CompilerNotFoundError
        As :func:`build`.
    """
    problems = {}
    for model, path in build(name).items():
        problems[model] = list(validate_fmu(str(path)))
        if progress is not None:
            count = len(problems[model])
            progress(f"{model}: {'valid' if count == 0 else f'{count} problems'}")
    return problems
