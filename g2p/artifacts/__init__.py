"""Pipeline artifacts: the Parquet schema (column names in one place) and safe writing."""

import hashlib
from pathlib import Path


def file_sha256(path: str | Path) -> str:
    """A file's SHA-256 (hex), read in chunks: the digest the recordings and the kernel cache keep beside them."""
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()
