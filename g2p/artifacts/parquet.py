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


def write_table(table: pa.Table, path: str | Path, meta: Mapping[str, str]) -> Path:
    """Write `table` with `meta` in the file metadata; a temp file is renamed into place, so an
    interrupted job never leaves a partial Parquet file behind."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    existing = table.schema.metadata or {}
    table = table.replace_schema_metadata({**existing, **{k.encode(): v.encode() for k, v in meta.items()}})
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        pq.write_table(table, tmp, compression="zstd")
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def read_table(path: str | Path, columns: list[str] | None = None, filters=None) -> pa.Table:
    return pq.read_table(path, columns=columns, filters=filters)


def read_meta(path: str | Path) -> dict[str, str]:
    md = pq.read_schema(path).metadata or {}
    return {k.decode(): v.decode() for k, v in md.items() if k.startswith(b"g2p.")}
