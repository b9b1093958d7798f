"""FMU files before fmpy sees them: regular .fmu files of bounded size, bounded extraction, trust.

Loading an FMU runs its native code (a shared library's constructors run on load), with
the rights of the process.  :func:`check_fmu_file` refuses what is not a regular ``.fmu``
file of at most :data:`MAX_FMU_BYTES` (``/dev/zero``, a folder, a FIFO), a zip whose
members would unpack to more than :data:`MAX_EXTRACTED_BYTES` or :data:`MAX_MEMBERS`
files or outside the folder, and, unless the config says ``trusted = true``, a file
that anyone may replace: the file or its folder world-writable.  :func:`extract_fmu`
unpacks within the same bounds; :func:`kept_cwd` restores the working directory that
fmpy changes while loading a binary and does not restore when the load fails.
Imports nothing of hfcosim but its errors.
"""

from __future__ import annotations

import contextlib
import os
import stat
import zipfile
from pathlib import Path, PurePosixPath
from typing import Iterator

from ..errors import FMUError

__all__ = ["MAX_FMU_BYTES", "MAX_EXTRACTED_BYTES", "MAX_MEMBERS", "check_fmu_file", "extract_fmu", "kept_cwd"]

#: Largest .fmu file: the FMUs built here are below 100 kB; 256 MB leaves room for tabulated models.
MAX_FMU_BYTES: int = 256 * 1024 * 1024
#: Most bytes one FMU may unpack to in the temp folder.
MAX_EXTRACTED_BYTES: int = 1024 * 1024 * 1024
#: Most members of one FMU archive.
MAX_MEMBERS: int = 10_000


def check_fmu_file(path: str | os.PathLike[str], trusted: bool = False) -> Path:
    """``path`` if it is a usable FMU file, else :class:`~hfcosim.errors.FMUError` saying what is allowed.

    Parameters
    ----------
    path : str or Path
    trusted : bool
        Accept a file that is world-writable or sits in a world-writable folder.
    """
    path = Path(path)
    if path.suffix.lower() != ".fmu":
        raise FMUError(f"{path}: not an .fmu file; allowed: a regular file whose name ends in .fmu")
    try:
        st = path.stat()
    except FileNotFoundError:
        raise FMUError(f"{path}: FMU file not found") from None
    except (OSError, ValueError) as exc:
        raise FMUError(f"{path}: cannot read the FMU file: {exc}") from None
    if not stat.S_ISREG(st.st_mode):
        raise FMUError(f"{path}: not a regular file; allowed: a regular .fmu file")
    if st.st_size > MAX_FMU_BYTES:
        raise FMUError(f"{path}: {st.st_size} bytes; allowed: at most {MAX_FMU_BYTES} bytes")
    if not trusted:
        folder = path.resolve().parent
        for where, mode in ((path, st.st_mode), (folder, folder.stat().st_mode)):
            if mode & stat.S_IWOTH:
                raise FMUError(f"{path}: loading an FMU runs its code, and {where} is world-writable; allowed: "
                               f"an FMU that only its owner can replace, or trusted = true in the component's "
                               f"config")
    try:
        with zipfile.ZipFile(path) as zf:
            _check_members(path, zf.infolist())
    except zipfile.BadZipFile:
        raise FMUError(f"{path}: not an FMU (not a zip archive)") from None
    except OSError as exc:
        raise FMUError(f"{path}: cannot read the FMU file: {exc}") from None
    return path


def _check_members(path: Path, members: list[zipfile.ZipInfo]) -> None:
    if len(members) > MAX_MEMBERS:
        raise FMUError(f"{path}: {len(members)} archive members; allowed: at most {MAX_MEMBERS}")
    total = sum(m.file_size for m in members)
    if total > MAX_EXTRACTED_BYTES:
        raise FMUError(f"{path}: unpacks to {total} bytes; allowed: at most {MAX_EXTRACTED_BYTES}")
    for m in members:
        name = PurePosixPath(m.filename.replace("\\", "/"))
        if name.is_absolute() or ".." in name.parts:
            raise FMUError(f"{path}: archive member {m.filename!r} would unpack outside its folder")


def extract_fmu(path: str | os.PathLike[str], into: str | os.PathLike[str]) -> None:
    """Unpack ``path`` into ``into``, counting the bytes actually written against the bounds."""
    path, into = Path(path), Path(into)
    written = 0
    try:
        with zipfile.ZipFile(path) as zf:
            members = zf.infolist()
            _check_members(path, members)
            for m in members:
                target = into / m.filename
                if m.is_dir():
                    target.mkdir(parents=True, exist_ok=True)
                    continue
                target.parent.mkdir(parents=True, exist_ok=True)
                with zf.open(m) as src, open(target, "wb") as dst:
                    while True:
                        chunk = src.read(1 << 20)
                        if not chunk:
                            break
                        written += len(chunk)
                        if written > MAX_EXTRACTED_BYTES:
                            raise FMUError(f"{path}: unpacks to more than {MAX_EXTRACTED_BYTES} bytes")
                        dst.write(chunk)
                mode = (m.external_attr >> 16) & 0o777
                if mode:
                    os.chmod(target, mode & 0o755)
    except zipfile.BadZipFile as exc:
        raise FMUError(f"{path}: bad FMU archive: {exc}") from None


@contextlib.contextmanager
def kept_cwd() -> Iterator[None]:
    """Restore the working directory after the block (fmpy changes it while loading a binary)."""
    cwd = os.getcwd()
    try:
        yield
    finally:
        with contextlib.suppress(OSError):
            os.chdir(cwd)

