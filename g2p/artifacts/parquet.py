"""Write Parquet atomically with provenance metadata; read tables back, verified.

Integrity: every file is written with Parquet page checksums (CRC32 of each data page, which the
reader verifies), and its footer carries `g2p.integrity`, a SHA-256 of what page checksums do not
cover: the schema, the `g2p.*` key-value metadata and the row count. Reads check both and read
every row group (filters are applied after reading, never by pruning row groups on footer
statistics), so a damaged file raises `CorruptArtifactError` naming it instead of giving numbers.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import subprocess
from collections.abc import Iterator, Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

INTEGRITY_KEY = "g2p.integrity"
_PACKAGES = ("g2p", "mujoco", "torch", "numpy", "pyarrow", "scipy", "rerun-sdk", "hydra-core", "snakemake")


def package_versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for p in _PACKAGES:
        try:
            out[p] = metadata.version(p)
        except metadata.PackageNotFoundError:
            out[p] = "not installed"
    return out


def git_revision() -> str:
    try:
        root = Path(__file__).resolve().parents[2]
        rev = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=5)
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5)
        if rev.returncode:
            return "unknown"
        return rev.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def provenance(config_hash: str, seed: int, extra: Mapping[str, Any] | None = None) -> dict[str, str]:
    meta = {"g2p.config_hash": config_hash, "g2p.seed": str(seed),
            "g2p.versions": json.dumps(package_versions(), sort_keys=True)}
    for k, v in (extra or {}).items():
        meta[f"g2p.{k}"] = v if isinstance(v, str) else json.dumps(v, sort_keys=True, default=str)
    return meta


def temp_path(path: Path) -> Path:
    """A fresh temporary sibling of `path`; stale ones from killed jobs are removed first."""
    for stale in path.parent.glob(f".{path.name}.*.tmp"):
        stale.unlink(missing_ok=True)
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


def readable_as_others(path: Path) -> None:
    """Give a file the mode the user's umask gives a new file (0644 under umask 022): writers that
    create it private (safetensors: 0600) would leave a shared study's artifact unreadable to others."""
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(path, 0o666 & ~mask)


def write_text(text: str, path: str | Path) -> Path:
    """Write a text artifact (Markdown, YAML) through a temporary file renamed into place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_path(path)
    tmp.write_text(text)
    os.replace(tmp, path)
    return path


class CorruptArtifactError(ValueError):
    """An artifact that fails its integrity checks (the message names the file)."""


# What `read_table` says of a file whose schema, g2p metadata or row count are not its record's.
INTEGRITY_MISMATCH = "its schema, metadata or row count differ from its integrity record"


def rebuild_command(target: str | Path) -> str:
    """How the pipeline makes `target` (a file or a rule) again, with everything computed from it."""
    return (f"`snakemake --cores all all --forcerun {target}` with the run's own --config overrides, if it had any "
            f"(after the quick first look: `--config overrides='[\"preset=quick\"]'`; without them Snakemake plans "
            f"the default study)")


def corrupt(path: str | Path, what: str, remedy: str | None = None) -> CorruptArtifactError:
    """The error for a damaged artifact: `what` is wrong with it, then how to make it again
    (`remedy`; by default the pipeline's --forcerun)."""
    remedy = remedy or (f"The file is damaged (or was not written by this version of g2p): rebuild it and everything "
                        f"computed from it with {rebuild_command(path)}")
    what = " ".join(str(what).split())  # one line: a library's message (thrift's, say) may hold line breaks
    exc = CorruptArtifactError(f"{path}: {what}. {remedy}")
    exc.what = what  # what is wrong, without the file and the remedy
    return exc


def _integrity(schema: pa.Schema, meta: Mapping[str, str], rows: int) -> str:
    """The `g2p.integrity` record: row count and a SHA-256 of schema, g2p.* metadata and rows."""
    body = {"schema": [[f.name, str(f.type)] for f in schema], "rows": rows,
            "meta": {k: v for k, v in meta.items() if k.startswith("g2p.") and k != INTEGRITY_KEY}}
    digest = hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()
    return json.dumps({"rows": rows, "sha256": digest})


def _writer_options(kwargs: Mapping[str, Any]) -> dict[str, Any]:
    # Page checksums are always on: the reader verifies them.
    return {"compression": "zstd", **kwargs, "write_page_checksum": True}


def write_table(table: pa.Table, path: str | Path, meta: Mapping[str, str], **writer_kwargs: Any) -> Path:
    """Write `table` with `meta` in the file metadata; a temp file is renamed into place, so an
    interrupted job never leaves a partial Parquet file behind. `writer_kwargs` go to
    `pyarrow.parquet.write_table` (zstd by default; page checksums always)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    existing = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}
    full = {**existing, **meta}
    full[INTEGRITY_KEY] = _integrity(table.schema, full, table.num_rows)
    table = table.replace_schema_metadata({k.encode(): v.encode() for k, v in full.items()})
    tmp = temp_path(path)
    try:
        pq.write_table(table, tmp, **_writer_options(writer_kwargs))
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


class ParquetSink:
    """Append tables to one Parquet file as row groups; renamed into place only on `close()`.

    Long stages stream their logs through it, so memory stays bounded; an interrupted stage
    leaves only its temporary file, which is removed.
    """

    def __init__(self, path: str | Path, schema: pa.Schema, meta: Mapping[str, str], **writer_kwargs: Any):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = temp_path(self.path)
        self.schema, self.meta, self.rows = schema, dict(meta), 0
        md = {k.encode(): v.encode() for k, v in meta.items()}
        self.writer = pq.ParquetWriter(self.tmp, schema.with_metadata(md), **_writer_options(writer_kwargs))

    def write(self, table: pa.Table) -> None:
        self.writer.write_table(table)
        self.rows += table.num_rows

    def close(self, meta: Mapping[str, str] | None = None) -> Path:
        """Finish the file (`meta` is added to its metadata) and rename it into place."""
        extra = dict(meta or {})
        extra[INTEGRITY_KEY] = _integrity(self.schema, {**self.meta, **extra}, self.rows)
        self.writer.add_key_value_metadata(extra)
        self.writer.close()
        os.replace(self.tmp, self.path)
        return self.path

    def abort(self) -> None:
        self.writer.close()
        self.tmp.unlink(missing_ok=True)

    def __enter__(self) -> ParquetSink:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            self.abort()


# What a damaged file can raise while pyarrow parses or decodes it.
READ_ERRORS = (pa.ArrowException, OSError, ValueError, KeyError, IndexError, UnicodeDecodeError)


def _open_verified(path: str | Path) -> tuple[pq.ParquetFile, dict[str, str], int]:
    """Open `path` with page-checksum verification and check its footer against `g2p.integrity`.
    Returns the file, its g2p.* metadata (without the record) and its row count."""
    if not Path(path).is_file():
        raise FileNotFoundError(f"{path}: no such Parquet file")
    try:
        pf = pq.ParquetFile(path, page_checksum_verification=True)
        md = pf.metadata
        meta = {k.decode(): v.decode() for k, v in (md.metadata or {}).items() if k.startswith(b"g2p.")}
        schema, rows = pf.schema_arrow, md.num_rows
        group_rows = sum(md.row_group(i).num_rows for i in range(md.num_row_groups))
    except READ_ERRORS as exc:
        raise corrupt(path, f"its footer cannot be read ({exc})") from exc
    record = meta.pop(INTEGRITY_KEY, None)
    if record is None:
        raise corrupt(path, f"it has no {INTEGRITY_KEY} record")
    if record != _integrity(schema, meta, rows) or group_rows != rows:
        raise corrupt(path, INTEGRITY_MISMATCH)
    return pf, meta, rows


def filter_columns(filters: Any) -> list[str] | None:
    """Columns named by DNF `filters` ([(col, op, val), ...] or [[...], ...]); None: unknown."""
    if isinstance(filters, list):
        terms = [t for f in filters for t in (f if isinstance(f, list) else [f])]
        if all(isinstance(t, tuple) and t and isinstance(t[0], str) for t in terms):
            return [t[0] for t in terms]
    return None


def read_table(path: str | Path, columns: list[str] | None = None, filters=None) -> pa.Table:
    """`columns` of the file at `path`, verified (see the module docstring); `filters` as
    `pyarrow.parquet.read_table` takes them, applied to the rows read (every row group is read,
    one at a time: a filtered read holds one row group and the rows kept, not the whole file)."""
    pf, _, rows = _open_verified(path)
    names = pf.schema_arrow.names
    want = list(columns) if columns is not None else names
    by = filter_columns(filters) if filters is not None else []
    need = names if by is None else list(dict.fromkeys(want + by))
    unknown = [c for c in need if c not in names]
    if unknown:
        raise ValueError(f"{path} has no columns {unknown}; it has {names}")
    if filters is None:
        try:
            table = pf.read(columns=need)
        except READ_ERRORS as exc:
            raise corrupt(path, f"its data fails verification ({exc})") from exc
        if table.num_rows != rows:
            raise corrupt(path, f"{table.num_rows} rows read, its integrity record says {rows}")
        return table.select(want)
    keep = pq.filters_to_expression(filters)
    parts = [group.filter(keep).select(want) for group in _row_groups(pf, path, rows, need)]
    if not parts:
        return pa.schema([pf.schema_arrow.field(c) for c in want]).empty_table()
    return pa.concat_tables(parts)


def read_row_groups(path: str | Path, columns: list[str]) -> Iterator[pa.Table]:
    """`columns` of the file at `path`, verified as `read_table` verifies it, one row group at a
    time (memory bounded by the largest row group, whatever the file's size)."""
    pf, _, rows = _open_verified(path)
    unknown = [c for c in columns if c not in pf.schema_arrow.names]
    if unknown:
        raise ValueError(f"{path} has no columns {unknown}; it has {pf.schema_arrow.names}")
    yield from _row_groups(pf, path, rows, columns)


def _row_groups(pf: pq.ParquetFile, path: str | Path, rows: int, columns: list[str]) -> Iterator[pa.Table]:
    """The row groups of an opened, footer-verified file, each read (page checksums verified) in
    turn; the row count is checked against the integrity record at the end."""
    seen = 0
    for i in range(pf.num_row_groups):
        try:
            group = pf.read_row_group(i, columns=list(columns))
        except READ_ERRORS as exc:
            raise corrupt(path, f"its data fails verification in row group {i} ({exc})") from exc
        seen += group.num_rows
        yield group
    if seen != rows:
        raise corrupt(path, f"{seen} rows read, its integrity record says {rows}")


def read_meta(path: str | Path) -> dict[str, str]:
    """The g2p.* key-value metadata of a Parquet file (schema metadata and any added at close),
    verified against its integrity record."""
    return _open_verified(path)[1]
