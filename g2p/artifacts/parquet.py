"""Write Parquet atomically with provenance metadata; read tables back."""

from __future__ import annotations

import json
import os
import platform
import subprocess
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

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


def write_text(text: str, path: str | Path) -> Path:
    """Write a text artifact (Markdown, YAML) through a temporary file renamed into place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_path(path)
    tmp.write_text(text)
    os.replace(tmp, path)
    return path


def write_table(table: pa.Table, path: str | Path, meta: Mapping[str, str]) -> Path:
    """Write `table` with `meta` in the file metadata; a temp file is renamed into place, so an
    interrupted job never leaves a partial Parquet file behind."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    existing = table.schema.metadata or {}
    table = table.replace_schema_metadata({**existing, **{k.encode(): v.encode() for k, v in meta.items()}})
    tmp = temp_path(path)
    try:
        pq.write_table(table, tmp, compression="zstd")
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

    def __init__(self, path: str | Path, schema: pa.Schema, meta: Mapping[str, str]):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = temp_path(self.path)
        md = {k.encode(): v.encode() for k, v in meta.items()}
        self.writer = pq.ParquetWriter(self.tmp, schema.with_metadata(md), compression="zstd")

    def write(self, table: pa.Table) -> None:
        self.writer.write_table(table)

    def close(self, meta: Mapping[str, str] | None = None) -> Path:
        if meta:
            self.writer.add_key_value_metadata(dict(meta))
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


def read_table(path: str | Path, columns: list[str] | None = None, filters=None) -> pa.Table:
    return pq.read_table(path, columns=columns, filters=filters)


def read_meta(path: str | Path) -> dict[str, str]:
    """The g2p.* key-value metadata of a Parquet file (schema metadata and any added at close)."""
    md = pq.ParquetFile(path).metadata.metadata or {}
    return {k.decode(): v.decode() for k, v in md.items() if k.startswith(b"g2p.")}
