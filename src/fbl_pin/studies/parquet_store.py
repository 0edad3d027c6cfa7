"""The output folder of a sweep: a Parquet dataset, partitioned by controller, resumable.

Layout::

    DIR/_manifest.json                       the spec, its digest, kind and columns
    DIR/controller=ctc/chunk-00000.parquet   rows of chunk 0 run by "ctc"
    DIR/_done/chunk-00000                    chunk 0 is complete (all its files written)

A training sweep is partitioned by role (``DIR/role=nctc/...``) and keeps its trained
networks in ``DIR/networks/`` (written before the chunk is marked done).

Every file is written under a temporary name (starting with ``.``) and renamed into place,
so a reader never sees half a file, and :mod:`pyarrow.dataset` skips the files starting
with ``_`` or ``.``. A chunk's files have fixed names: a chunk rerun after an interruption
overwrites its own partial output, so no row is ever duplicated; chunks marked done are
skipped.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.dataset as ds
import pyarrow.parquet as pq

from .._files import output_folder
from ..exceptions import InvalidArgument
from .sweep_tasks import SweepSpec, partition_of, task_schema

MANIFEST = "_manifest.json"
DONE = "_done"


def _replace(path: Path, data: bytes | None = None, table: pa.Table | None = None) -> None:
    """Write ``path`` atomically (temporary ``.name.tmp`` in the same folder, renamed)."""
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        if table is not None:
            pq.write_table(table, temporary)
        else:
            temporary.write_bytes(data or b"")
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)


class SweepStore:
    """The Parquet dataset of one sweep in ``folder``.

    Parameters
    ----------
    folder : str or pathlib.Path
        Output folder; created if missing.
    spec : Sweep or TrainingSweep
        The sweep whose rows the folder holds.
    resume : bool
        Continue a sweep already in the folder (its manifest must name the same spec);
        without it, a folder holding any sweep's data is refused.

    Raises
    ------
    InvalidArgument
        If the folder holds another sweep's data (a different spec digest), or any sweep's
        data without ``resume``, or files that are not a sweep's.
    """

    def __init__(self, folder: str | Path, spec: SweepSpec, *, resume: bool = False):
        self.folder = output_folder(folder)
        self.spec = spec
        self.partition = partition_of(spec)
        if not check_folder(self.folder, spec, resume=resume):
            document = {
                "digest": spec.digest(),
                "kind": "training" if self.partition == "role" else "runs",
                "partition": self.partition,
                "columns": task_schema(spec).names,
                "spec": spec.to_dict(),
            }
            _replace(self.folder / MANIFEST, (json.dumps(document, indent=2) + "\n").encode())
        (self.folder / DONE).mkdir(exist_ok=True)

    def done(self) -> set[int]:
        """Indices of the chunks already complete."""
        chunks = set()
        for path in (self.folder / DONE).iterdir():
            if path.name.startswith("chunk-"):
                chunks.add(int(path.name.removeprefix("chunk-")))
        return chunks

    def write(self, chunk: int, table: pa.Table, files: dict[str, bytes] | None = None) -> None:
        """Write ``files``, the rows of ``chunk`` (one file per partition), mark it done.

        ``files`` maps paths relative to the folder (``networks/NAME.npz``, names the
        task built from ``[a-z0-9_-]``) to their bytes; a path that leaves the folder is
        refused.
        """
        for relative, data in (files or {}).items():
            target = (self.folder / relative).resolve()
            if self.folder.resolve() not in target.parents or relative.startswith("_"):
                raise InvalidArgument(f"a task returned a file outside {self.folder}: {relative!r}")
            target.parent.mkdir(parents=True, exist_ok=True)
            _replace(target, data)
        key = self.partition
        controllers = table.column(key)
        for name in sorted(set(controllers.to_pylist())):
            rows = table.filter(pc.equal(controllers, name)).drop_columns([key])
            part = self.folder / f"{key}={name}"
            part.mkdir(exist_ok=True)
            _replace(part / f"chunk-{chunk:05d}.parquet", table=rows)
        _replace(self.folder / DONE / f"chunk-{chunk:05d}")

    def read(self) -> pa.Table:
        """The whole table, sorted by run (``controller`` back as a string column)."""
        return read_sweep(self.folder)


def check_folder(folder: str | Path, spec: SweepSpec, *, resume: bool = False) -> bool:
    """Refuse an output folder that ``spec`` cannot write into (nothing is written).

    Returns
    -------
    bool
        Whether the folder already holds this sweep (and ``resume`` is set).

    Raises
    ------
    InvalidArgument
        If the folder holds another sweep's data (a different spec digest), this sweep's
        data without ``resume``, or other files; or it is a file.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise InvalidArgument(f"--out {folder} is an existing file; give the path of a folder")
    manifest = folder / MANIFEST
    digest = spec.digest()
    if manifest.exists():
        try:
            stored = json.loads(manifest.read_text()).get("digest")
        except (ValueError, AttributeError):
            stored = None
        if stored != digest:
            raise InvalidArgument(
                f"--out {folder} holds another sweep's data (spec digest "
                f"{str(stored)[:12]}, this spec {digest[:12]}); choose another folder"
            )
        if not resume:
            raise InvalidArgument(
                f"--out {folder} already holds this sweep's data; pass --resume to "
                "finish it, or choose another folder"
            )
        return True
    if folder.is_dir():
        others = [p.name for p in folder.iterdir() if not p.name.startswith(".")]
        if others:
            raise InvalidArgument(
                f"--out {folder} is not empty and holds no sweep ({others[:3]}); "
                "choose an empty or new folder"
            )
    return False


def read_sweep(folder: str | Path) -> pa.Table:
    """The table of the sweep in ``folder``, one row per run, sorted by run index.

    Raises
    ------
    InvalidArgument
        If ``folder`` holds no sweep.
    """
    folder = Path(folder)
    manifest = read_manifest(folder)
    key = manifest["partition"]
    files = sorted(folder.glob(f"{key}=*/chunk-*.parquet"))
    if not files:
        raise InvalidArgument(f"{folder} holds no rows yet")
    dataset = ds.dataset(
        [str(f) for f in files],
        format="parquet",
        partitioning=ds.partitioning(pa.schema([(key, pa.string())]), flavor="hive"),
        partition_base_dir=str(folder),
    )
    table = dataset.to_table()
    order = [name for name in manifest["columns"] if name in table.column_names]
    return table.select(order).sort_by("run")


def read_manifest(folder: str | Path) -> dict[str, Any]:
    """The manifest of the sweep in ``folder``: digest, kind, partition, columns, spec.

    Raises
    ------
    InvalidArgument
        If ``folder`` holds no sweep, or its manifest is not one.
    """
    path = Path(folder) / MANIFEST
    if not path.is_file():
        raise InvalidArgument(f"{folder} holds no sweep (no {MANIFEST})")
    try:
        document = json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError) as error:
        raise InvalidArgument(f"{path} is not a sweep manifest ({error})") from None
    if (
        not isinstance(document, dict)
        or document.get("partition") not in ("controller", "role")
        or not isinstance(document.get("columns"), list)
        or not all(isinstance(c, str) for c in document["columns"])
    ):
        raise InvalidArgument(
            f"{path} is not a sweep manifest of this version (no partition or columns); "
            "run the sweep again into a new folder"
        )
    return document
