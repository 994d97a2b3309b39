"""An FMU's zip archive checked before a byte of it is decompressed: names, sizes, compression ratio.

:func:`check_members` reads the zip's central directory only and refuses (:class:`ArchiveError`, naming
the member) an archive with

- more than :data:`MAX_MEMBERS` members, or two of one name;
- a member name that is absolute, climbs out (``..``), holds a backslash, a drive (``C:``) or a NUL,
  or a member that is a symbolic link;
- a member of more than :data:`MAX_MEMBER_BYTES` once decompressed, or members of more than
  :data:`MAX_TOTAL_BYTES` together;
- a member larger than :data:`RATIO_FLOOR` that decompresses to more than :data:`MAX_RATIO` times its
  compressed size (a zip bomb: zeros deflate about a thousandfold; the FMU's members, 3-10x).

``zipfile`` never returns more than a member's declared size (and a member whose bytes do not match
its CRC is an error), so after these checks :func:`read_member` and :func:`extract` decompress at most
the declared, bounded sizes. :func:`extract` writes into a folder the caller made and owns.
"""

from __future__ import annotations

import hashlib
import stat
import zipfile
import zlib
from pathlib import Path, PurePosixPath

#: Most members of one FMU (the native one has 13, the python one about 40).
MAX_MEMBERS = 1000
#: Largest member once decompressed (bytes): the biggest, a library, is under 1 MiB.
MAX_MEMBER_BYTES = 64 * 2**20
#: Most bytes of all members together once decompressed.
MAX_TOTAL_BYTES = 256 * 2**20
#: Largest decompressed / compressed size of a member above :data:`RATIO_FLOOR` bytes.
MAX_RATIO = 100
#: Members up to this size (bytes) are not held to :data:`MAX_RATIO` (a small file of spaces may deflate 200x).
RATIO_FLOOR = 2**20
#: Errors a damaged member raises while it is decompressed (an unknown compression method too).
READ_ERRORS = (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError)


class ArchiveError(ValueError):
    """The archive breaks one of the rules of this module (the message names the member)."""


def _name_problem(name: str) -> str | None:
    """What is wrong with a member name, or None for a relative POSIX path that stays inside."""
    path = PurePosixPath(name)
    if not name or "\\" in name or "\0" in name or path.is_absolute() or ".." in path.parts \
            or (len(name) > 1 and name[1] == ":"):
        return "is not a relative path inside the archive"
    return None


def check_members(archive: zipfile.ZipFile) -> list[zipfile.ZipInfo]:
    """The archive's members (directories included), after the checks of the module docstring.

    Raises
    ------
    ArchiveError
        Naming the first member that breaks a rule.
    """
    members = archive.infolist()
    if len(members) > MAX_MEMBERS:
        raise ArchiveError(f"{len(members)} members, at most {MAX_MEMBERS} expected")
    seen: set[str] = set()
    total = 0
    for item in members:
        shown = repr(item.filename[:200])
        problem = _name_problem(item.filename)
        if problem:
            raise ArchiveError(f"member {shown} {problem}")
        if item.filename in seen:
            raise ArchiveError(f"member {shown} appears twice")
        seen.add(item.filename)
        if stat.S_ISLNK(item.external_attr >> 16):
            raise ArchiveError(f"member {shown} is a symbolic link")
        if item.file_size > MAX_MEMBER_BYTES:
            raise ArchiveError(f"member {shown} decompresses to {item.file_size} bytes, "
                               f"at most {MAX_MEMBER_BYTES} expected")
        if item.file_size > RATIO_FLOOR and item.file_size > MAX_RATIO * max(item.compress_size, 1):
            raise ArchiveError(f"member {shown} decompresses {item.file_size / max(item.compress_size, 1):.0f}x "
                               f"({item.compress_size} to {item.file_size} bytes), at most {MAX_RATIO}x expected")
        total += item.file_size
        if total > MAX_TOTAL_BYTES:
            raise ArchiveError(f"members decompress to more than {MAX_TOTAL_BYTES} bytes together")
    return members


def read_member(archive: zipfile.ZipFile, name: str, max_bytes: int) -> bytes:
    """The bytes of member ``name`` of a checked archive, refused (:class:`ArchiveError`) when it declares
    more than ``max_bytes`` or is damaged; KeyError when there is no such member."""
    item = archive.getinfo(name)
    if item.file_size > max_bytes:
        raise ArchiveError(f"member {name} decompresses to {item.file_size} bytes, at most {max_bytes} expected")
    try:
        with archive.open(item) as f:
            return f.read(max_bytes + 1)
    except READ_ERRORS as exc:
        raise ArchiveError(f"member {name} fails its CRC check or cannot be decompressed ({exc})") from None


def member_sha256(archive: zipfile.ZipFile, item: zipfile.ZipInfo) -> str:
    """SHA-256 of a member's decompressed bytes (read in chunks; :class:`ArchiveError` when damaged)."""
    h = hashlib.sha256()
    try:
        with archive.open(item) as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
    except READ_ERRORS as exc:
        raise ArchiveError(f"member {item.filename} fails its CRC check or cannot be decompressed ({exc})") from None
    return h.hexdigest()


def extract(archive: zipfile.ZipFile, dest: Path) -> None:
    """Write every member of the archive under the existing folder ``dest`` (checked first: nothing is
    written outside it, nothing beyond the bounds); libraries keep their executable bit."""
    dest = Path(dest)
    for item in check_members(archive):
        target = dest.joinpath(*PurePosixPath(item.filename).parts)
        if item.is_dir():
            target.mkdir(parents=True, exist_ok=True)
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        try:
            with archive.open(item) as src, open(target, "xb") as out:
                for chunk in iter(lambda: src.read(1 << 20), b""):
                    out.write(chunk)
        except READ_ERRORS as exc:   # a write error (disk full, permissions) is an OSError, raised as is
            raise ArchiveError(f"member {item.filename} fails its CRC check or cannot be decompressed "
                               f"({exc})") from None
        if (item.external_attr >> 16) & 0o111:
            target.chmod(0o755)
