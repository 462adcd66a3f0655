"""Pipeline artifacts: the Parquet schema (column names in one place) and safe writing."""
