"""Files on disk: atomic writes, strict JSON, and bounded reading of untrusted ``.npz`` files.

Writing
    :func:`atomic_write` (and :func:`atomic_savez`) write a file through a temporary file in
    the same folder that is renamed over the target, so that a crash never leaves a
    truncated file behind; :func:`write_temporary` is its first half, for callers that
    rename several files in a chosen order. :func:`json_text` is the only way the library
    turns data into JSON: ``allow_nan=False``, so that ``NaN`` and ``Infinity`` (which are
    not JSON) can never be written; :func:`finite_or_none` replaces them by ``null`` where a
    writer decides that this is the right record.

Reading
    Files given to the library may be hostile: :func:`parse_json` and :func:`read_json`
    accept standard JSON only (no ``NaN``/``Infinity``, no number that overflows a float),
    nested at most :data:`MAX_JSON_DEPTH` levels; :class:`NpzReader` reads a NumPy ``.npz``
    archive from its zip headers first, refuses entries beyond stated size limits or with
    unknown names before decompressing anything, and decompresses only the entries asked
    for, after checking their ``.npy`` header (dtype and shape) against what the caller
    expects. Every refusal is an :class:`~fbl_pin.exceptions.InvalidArgument` whose message
    names the entry; callers prefix the file.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import struct
import zlib
from collections.abc import Callable, Collection
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any, BinaryIO

import numpy as np
from numpy.typing import NDArray

from .exceptions import InvalidArgument

#: Deepest nesting of arrays and objects :func:`parse_json` accepts (a scalar has depth 0).
MAX_JSON_DEPTH = 32

if TYPE_CHECKING:
    import zipfile


def _archive_errors() -> tuple[type[BaseException], ...]:
    """Errors the standard library and NumPy raise on a malformed archive or ``.npy`` entry.

    A function, so that ``zipfile`` (some 3 ms) is imported only by a process that reads an
    archive (an ``except`` clause evaluates it only when an exception is raised).
    """
    import zipfile

    return (
        OSError,
        EOFError,
        ValueError,
        TypeError,
        NotImplementedError,
        zipfile.BadZipFile,
        zlib.error,
    )


# -- writing -------------------------------------------------------------------------------
def output_folder(folder: str | os.PathLike[str]) -> Path:
    """Create ``folder`` (with its parents) for output files; return it as a Path.

    Raises
    ------
    InvalidArgument
        If ``folder`` or one of its parents is an existing file, or the folder cannot be
        created (the message names it and the operating system's reason).
    """
    path = Path(folder)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError) as error:
        raise InvalidArgument(
            f"cannot write into {path}: {error.filename or path} is a file, not a folder; "
            "give the path of a folder"
        ) from error
    except OSError as error:
        raise InvalidArgument(f"cannot create the folder {path}: {error.strerror}") from error
    return path


def write_temporary(path: Path, write: Callable[[BinaryIO], object]) -> Path:
    """Write ``write(stream)`` to a new temporary file next to ``path``; return its path.

    The temporary file lives in ``path``'s folder (so that renaming it onto ``path`` is
    atomic), is flushed to disk, and gets the usual ``0644`` permissions (``mkstemp`` would
    leave ``0600``). On any error it is removed; the caller renames or removes it otherwise.
    """
    import tempfile

    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as stream:
            write(stream)
            stream.flush()
            os.fsync(stream.fileno())
        os.chmod(temporary, 0o644)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return Path(temporary)


def atomic_write(path: Path, write: Callable[[BinaryIO], object]) -> Path:
    """Write ``path`` through ``write(stream)`` on a temporary file, then rename it.

    See :func:`write_temporary`. On any error the temporary file is removed and ``path`` is
    untouched.

    Raises
    ------
    InvalidArgument
        If ``path`` is an existing folder, or its folder cannot be created.
    """
    path = Path(path)
    if path.is_dir():
        raise InvalidArgument(f"{path} is a folder; give the path of a file to write")
    output_folder(path.parent)
    temporary = write_temporary(path, write)
    try:
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    return path


def atomic_savez(path: Path, arrays: dict[str, NDArray[Any]]) -> Path:
    """:func:`numpy.savez` (uncompressed) written with :func:`atomic_write`."""
    return atomic_write(path, lambda stream: np.savez(stream, **arrays))  # type: ignore[arg-type]


def json_text(document: Any, *, indent: int | None = None) -> str:
    """``document`` as standard JSON text (``json.dumps(..., allow_nan=False)``).

    Parameters
    ----------
    document : object
        Dicts with string keys, lists, strings, finite numbers, booleans and None.
    indent : int, optional
        As for :func:`json.dumps`.

    Raises
    ------
    InvalidArgument
        If ``document`` holds NaN or infinity (not JSON: use :func:`finite_or_none` where
        ``null`` is the right record) or a value JSON cannot represent.
    """
    try:
        return json.dumps(document, indent=indent, allow_nan=False)
    except (TypeError, ValueError) as error:
        raise InvalidArgument(f"cannot be written as JSON: {error}") from error


def finite_or_none(value: Any) -> Any:
    """``value`` with every NaN or infinite float, at any depth, replaced by None.

    Dicts, lists and tuples are copied (tuples become lists); other values are returned as
    they are. Meant for data the library itself built, which is shallow.
    """
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: finite_or_none(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [finite_or_none(item) for item in value]
    return value


# -- reading JSON --------------------------------------------------------------------------
def _refuse_constant(name: str) -> float:
    raise ValueError(f"{name} is not JSON")


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"the number {text[:40]} overflows a float")
    return value


def _depth_exceeds(document: Any, limit: int) -> bool:
    """Whether ``document`` nests arrays/objects deeper than ``limit`` (no recursion)."""
    stack: list[tuple[Any, int]] = [(document, 0)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict | list):
            depth += 1
            if depth > limit:
                return True
            children = item.values() if isinstance(item, dict) else item
            stack.extend((child, depth) for child in children)
    return False


def parse_json(text: str | bytes, *, max_depth: int = MAX_JSON_DEPTH) -> Any:
    """The document of a JSON text, read strictly.

    Parameters
    ----------
    text : str or bytes
        JSON text (bytes are decoded as UTF-8).
    max_depth : int, optional
        Deepest nesting of arrays and objects accepted.

    Raises
    ------
    InvalidArgument
        If the text is not standard JSON (including ``NaN``, ``Infinity`` and numbers that
        overflow a float), or nests deeper than ``max_depth``. The message does not name
        the file: callers prefix it.
    """
    try:
        document = json.loads(text, parse_constant=_refuse_constant, parse_float=_finite_float)
    except RecursionError as error:
        raise InvalidArgument(
            f"is refused: its JSON nests deeper than {max_depth} levels"
        ) from error
    except (ValueError, TypeError) as error:  # JSONDecodeError, UnicodeDecodeError, ...
        raise InvalidArgument(f"is not valid JSON ({error})") from error
    if _depth_exceeds(document, max_depth):
        raise InvalidArgument(f"is refused: its JSON nests deeper than {max_depth} levels")
    return document


def read_json(path: Path, *, max_bytes: int, max_depth: int = MAX_JSON_DEPTH) -> Any:
    """The document of the JSON file ``path``, read strictly by :func:`parse_json`.

    Parameters
    ----------
    path : pathlib.Path
        The file.
    max_bytes : int
        Largest file accepted; a larger one is refused without being read.
    max_depth : int, optional
        As for :func:`parse_json`.

    Raises
    ------
    InvalidArgument
        If the file cannot be read, is larger than ``max_bytes`` or is not valid JSON; the
        message names the file.
    """
    try:
        with open(path, "rb") as stream:
            # read no more than the file holds: read(n) allocates n bytes up front
            size = os.fstat(stream.fileno()).st_size
            data = stream.read(min(size, max_bytes) + 1)
    except OSError as error:
        raise InvalidArgument(f"{path} is unreadable ({error})") from error
    if len(data) > max_bytes:
        raise InvalidArgument(f"{path} is larger than the limit of {max_bytes} bytes")
    try:
        return parse_json(data, max_depth=max_depth)
    except InvalidArgument as error:
        raise InvalidArgument(f"{path} {error}") from error


def sha256_of(stream: BinaryIO) -> tuple[str, int]:
    """SHA-256 (hex) and size in bytes of an open binary file, read from its start.

    The stream is left at its start again.
    """
    digest = hashlib.sha256()
    size = 0
    stream.seek(0)
    while chunk := stream.read(1 << 20):
        digest.update(chunk)
        size += len(chunk)
    stream.seek(0)
    return digest.hexdigest(), size


# -- reading .npz archives -----------------------------------------------------------------
#: End of central directory record: signature, disk numbers, entry counts, directory size
#: and offset, comment length.
_END_RECORD = struct.Struct("<4s4H2LH")
_END_SIGNATURE = b"PK\x05\x06"
#: Bytes of central directory allowed per entry (46 fixed + name + extra fields; NumPy's
#: entries take about 100).
_DIRECTORY_BYTES_PER_ENTRY = 512
_KIND_NAMES = {"f": "real floating point", "U": "a string"}


@dataclass(frozen=True)
class NpyHeader:
    """What the ``.npy`` header of an archive entry declares.

    Attributes
    ----------
    shape : tuple of int
        Array shape.
    dtype : numpy.dtype
        Element type.
    nbytes : int
        Bytes of array data the shape and dtype imply (checked against the zip header).
    """

    shape: tuple[int, ...]
    dtype: np.dtype[Any]
    nbytes: int


def _check_end_record(stream: BinaryIO, max_entries: int) -> None:
    """Refuse an archive whose central directory is larger than ``max_entries`` allow.

    ``zipfile`` reads the whole central directory into memory when it opens an archive;
    this reads only the end record (the last 22 bytes, or up to 64 KiB more if the archive
    has a comment) to bound it first. An archive without an end record is left to
    ``zipfile`` to report.
    """
    stream.seek(0, os.SEEK_END)
    size = stream.tell()
    tail_size = min(size, _END_RECORD.size + 0xFFFF)
    stream.seek(size - tail_size)
    tail = stream.read(tail_size)
    stream.seek(0)
    at = tail.rfind(_END_SIGNATURE)
    if at < 0 or len(tail) - at < _END_RECORD.size:
        return
    _, _, _, _, entries, directory_size, directory_offset, _ = _END_RECORD.unpack_from(tail, at)
    if entries == 0xFFFF or 0xFFFFFFFF in (directory_size, directory_offset):
        raise InvalidArgument(
            "it uses ZIP64 directory records, which only an archive beyond the size limits needs"
        )
    if entries > max_entries or directory_size > max_entries * _DIRECTORY_BYTES_PER_ENTRY:
        raise InvalidArgument(
            f"its zip directory lists {entries} entries in {directory_size} bytes, above the "
            f"limit of {max_entries} entries"
        )


def _membership(known: Collection[str] | Callable[[str], bool] | None) -> Callable[[str], bool]:
    """``known`` as a predicate on entry names (None: every name is known)."""
    if known is None:
        return lambda name: True
    if callable(known):
        return known
    return known.__contains__


class NpzReader:
    """Bounded reading of a NumPy ``.npz`` archive that may be hostile.

    Opening the archive reads only its zip headers (``zipfile.ZipFile.infolist``) and
    refuses, before decompressing anything: more than ``max_entries`` entries, an entry
    that is not a ``.npy`` array, a duplicate, an encrypted entry, a compression other than
    stored or deflated (the two NumPy writes), an entry whose uncompressed size
    (``file_size``) is above ``max_entry_bytes``, entries whose sizes add up to more than
    ``max_total_bytes``, and (with ``known``) an entry name the caller does not expect.
    :meth:`read` then decompresses one entry, after checking its ``.npy`` header (dtype,
    shape, and that they account for exactly the entry's size), so that memory stays
    bounded by the limits whatever the file says. Pickled (object) arrays are refused.

    Parameters
    ----------
    file : pathlib.Path or binary file
        The archive; an open file is read from its start and not closed by the reader.
    max_entries : int
        Most entries accepted.
    max_entry_bytes : int
        Largest uncompressed entry accepted [bytes].
    max_total_bytes : int
        Largest sum of the uncompressed entries [bytes].
    known : collection of str or callable, optional
        Entry names (without ``.npy``) the caller reads; any other entry is refused. When
        None, call :meth:`refuse_unknown` once the expected names are known.

    Raises
    ------
    InvalidArgument
        If the file is not a readable zip archive or breaks one of the rules above. The
        message names the entry, not the file: callers prefix it.

    Examples
    --------
    >>> with NpzReader(path, max_entries=8, max_entry_bytes=2**20,
    ...                max_total_bytes=2**23, known={"x"}) as archive:  # doctest: +SKIP
    ...     x = archive.read("x", kinds="f", ndim=1)
    """

    def __init__(
        self,
        file: Path | BinaryIO,
        *,
        max_entries: int,
        max_entry_bytes: int,
        max_total_bytes: int,
        known: Collection[str] | Callable[[str], bool] | None = None,
    ) -> None:
        self._owned: BinaryIO | None = None
        try:
            if isinstance(file, Path):
                stream: BinaryIO = open(file, "rb")  # closed by close()
                self._owned = stream
            else:
                stream = file
            _check_end_record(stream, max_entries)
            import zipfile

            self._zip = zipfile.ZipFile(stream)
        except _archive_errors() as error:
            self.close()
            raise InvalidArgument(f"not a NumPy .npz archive ({error})") from error
        except BaseException:
            self.close()
            raise
        try:
            self._entries = self._index(max_entries, max_entry_bytes, max_total_bytes, known)
        except BaseException:
            self.close()
            raise

    def _index(
        self,
        max_entries: int,
        max_entry_bytes: int,
        max_total_bytes: int,
        known: Collection[str] | Callable[[str], bool] | None,
    ) -> dict[str, zipfile.ZipInfo]:
        """Entries by name, checked from the zip headers alone (nothing decompressed)."""
        import zipfile

        is_known = _membership(known)
        infos = self._zip.infolist()
        if len(infos) > max_entries:
            raise InvalidArgument(f"it has {len(infos)} entries, above the limit of {max_entries}")
        entries: dict[str, zipfile.ZipInfo] = {}
        total = 0
        for info in infos:
            if info.is_dir() or not info.filename.endswith(".npy"):
                raise InvalidArgument(f"entry {info.filename!r} is not a .npy array")
            name = info.filename[: -len(".npy")]
            if name in entries:
                raise InvalidArgument(f"entry {name!r} appears twice")
            if info.flag_bits & 0x1:
                raise InvalidArgument(f"entry {name!r} is encrypted")
            if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
                raise InvalidArgument(
                    f"entry {name!r} uses zip compression method {info.compress_type}; "
                    "NumPy writes stored or deflated entries only"
                )
            if not is_known(name):
                raise InvalidArgument(f"entry {name!r} is not one this file should hold")
            if info.file_size > max_entry_bytes:
                raise InvalidArgument(
                    f"entry {name!r} holds {info.file_size} bytes uncompressed, above the "
                    f"limit of {max_entry_bytes} bytes"
                )
            total += info.file_size
            if total > max_total_bytes:
                raise InvalidArgument(
                    f"the entries hold more than the limit of {max_total_bytes} bytes uncompressed"
                )
            entries[name] = info
        return entries

    def __enter__(self) -> NpzReader:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:
        """Close the archive (and the file, when the reader opened it)."""
        archive = getattr(self, "_zip", None)
        if archive is not None:
            archive.close()
        if self._owned is not None:
            self._owned.close()
            self._owned = None

    @property
    def names(self) -> tuple[str, ...]:
        """Entry names, without ``.npy``, in archive order."""
        return tuple(self._entries)

    def refuse_unknown(self, known: Collection[str] | Callable[[str], bool]) -> None:
        """Refuse the archive if it holds an entry whose name is not ``known``.

        Raises
        ------
        InvalidArgument
            Naming the first unknown entry.
        """
        is_known = _membership(known)
        for name in self._entries:
            if not is_known(name):
                raise InvalidArgument(f"entry {name!r} is not one this file should hold")

    def header(
        self,
        name: str,
        *,
        kinds: str,
        shape: tuple[int, ...] | None = None,
        ndim: int | None = None,
    ) -> NpyHeader:
        """Check the ``.npy`` header of entry ``name`` without reading its data.

        Parameters
        ----------
        name : str
            Entry name, without ``.npy``.
        kinds : str
            Accepted ``numpy.dtype.kind`` letters, e.g. ``"f"`` (real floating point) or
            ``"U"`` (string).
        shape : tuple of int, optional
            Exact shape required.
        ndim : int, optional
            Number of dimensions required.

        Raises
        ------
        InvalidArgument
            If the entry is missing, its header is malformed, its dtype is not one of
            ``kinds`` (or holds Python objects), its shape is not the one required, or its
            shape and dtype do not account for exactly the entry's uncompressed size.
        """
        info = self._entries.get(name)
        if info is None:
            raise InvalidArgument(f"entry {name!r} is missing")
        try:
            with self._zip.open(info) as member:
                version = np.lib.format.read_magic(member)
                if version == (1, 0):
                    found, _, dtype = np.lib.format.read_array_header_1_0(member)
                elif version == (2, 0):
                    found, _, dtype = np.lib.format.read_array_header_2_0(member)
                else:
                    raise ValueError(f"unsupported .npy format version {version}")
                offset = member.tell()
        except _archive_errors() as error:
            raise InvalidArgument(
                f"entry {name!r} has a malformed .npy header ({error})"
            ) from error
        if dtype.hasobject or dtype.kind not in kinds:
            wanted = " or ".join(_KIND_NAMES.get(kind, repr(kind)) for kind in kinds)
            raise InvalidArgument(f"entry {name!r} has dtype {dtype}; it must be {wanted}")
        found = tuple(int(size) for size in found)
        if any(size < 0 for size in found):
            raise InvalidArgument(f"entry {name!r} declares the impossible shape {found}")
        if ndim is not None and len(found) != ndim:
            raise InvalidArgument(
                f"entry {name!r} has shape {found}; it must have {ndim} dimension(s)"
            )
        if shape is not None and found != tuple(shape):
            raise InvalidArgument(f"entry {name!r} has shape {found}; expected {tuple(shape)}")
        nbytes = math.prod(found) * dtype.itemsize
        if offset + nbytes != info.file_size:
            raise InvalidArgument(
                f"entry {name!r} declares shape {found} of {dtype} ({nbytes} bytes) but holds "
                f"{info.file_size - offset} bytes of data"
            )
        return NpyHeader(found, dtype, nbytes)

    def read(
        self,
        name: str,
        *,
        kinds: str,
        shape: tuple[int, ...] | None = None,
        ndim: int | None = None,
    ) -> NDArray[Any]:
        """Decompress entry ``name`` after checking its header with :meth:`header`.

        Parameters are those of :meth:`header`; the array is returned as stored (same dtype,
        bit-exact).

        Raises
        ------
        InvalidArgument
            As :meth:`header`, or if the data are corrupted (CRC mismatch, truncation).
        """
        header = self.header(name, kinds=kinds, shape=shape, ndim=ndim)
        try:
            with self._zip.open(self._entries[name]) as member:
                array = np.lib.format.read_array(member, allow_pickle=False)
        except _archive_errors() as error:
            raise InvalidArgument(f"entry {name!r} is corrupted ({error})") from error
        if array.shape != header.shape or array.dtype != header.dtype:  # pragma: no cover
            raise InvalidArgument(f"entry {name!r} changed while it was read")
        return array
