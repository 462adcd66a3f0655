"""Nothing wrong passes silently: damaged Parquet files and maps are refused naming the file,
invalid maps are refused naming the array, and physically invalid runs are flagged, not scored."""

from __future__ import annotations

import json
import struct

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from g2p.analysis.tables import metrics_from_files
from g2p.artifacts import schema as S
from g2p.artifacts.parquet import INTEGRITY_KEY, CorruptArtifactError, ParquetSink, read_meta, read_table, write_table
from g2p.inverse_map import _ARRAYS, DIGEST_KEY, META_KEY, MapBank, _digests, init_maps
from g2p.kinematics import kinematics
from g2p.plant import Leg
from g2p.plant.model import build_spec
from g2p.simulate import Trial, simulate

DT = 0.005
GAINS = {"P": (10.0, 15.0), "I": (2.0, 6.0)}
ADVICE = r"rebuild it and everything computed from it with `snakemake --cores all all --forcerun "


def refused(path) -> str:
    """The pattern of an integrity error for `path`."""
    return rf"{path}: .*{ADVICE}"


def flip(path, offset: int, mask: bytes) -> None:
    """XOR the bytes of `path` at `offset` with `mask`."""
    data = bytearray(path.read_bytes())
    data[offset:offset + len(mask)] = bytes(a ^ b for a, b in zip(data[offset:offset + len(mask)], mask))
    path.write_bytes(bytes(data))


def small_runs(cfg, legs, maps, n_runs: int = 4, n: int = 300):
    """A few short open- and closed-loop runs of a real cyclical task."""
    from g2p import tasks

    refs = [kinematics(tasks.load("cyclical", rng=np.random.default_rng(k), dt=DT, **cfg["task"]["cyclical"]), DT)[:n]
            for k in range(n_runs)]
    trials = [Trial(r, legs["in_air"], "open" if k % 2 else "closed", **GAINS) for k, r in enumerate(refs)]
    return trials, simulate(trials, maps, joint_range_margin=cfg["plant"]["joint_range_margin"]).check_finite()


def raw_table(trials, res) -> pa.Table:
    """The runs as a raw log (schema `S.RAW_SCHEMA`): signals from the result, one key per run."""
    n = [len(a) for a in res.actual]
    run = np.repeat(np.arange(len(n)), n)
    frame = np.concatenate([np.arange(k) for k in n])
    chassis = np.concatenate(res.chassis)
    signals = {}
    for names, arrs in ((S.Q_DES, res.desired), (S.Q, res.actual), (S.ACT, res.activations),
                        (S.QD_CMD, res.commanded_velocity)):
        signals.update(zip(names, np.concatenate(arrs).T))
    signals[S.CHASSIS[0]], signals[S.CHASSIS[1]] = chassis[:, 0], chassis[:, 2]
    strings = {S.EXPERIMENT: "cyclical", S.CONTROLLER: np.array([t.controller for t in trials])[run], S.CONDITION: "",
               S.MAP: "main", S.PLANT: "in_air"}
    cols = {}
    for f in S.RAW_SCHEMA:
        if f.name in signals:
            cols[f.name] = signals[f.name]
        elif f.name == S.FRAME_INDEX:
            cols[f.name] = frame
        elif f.name == S.TIMESTAMP:
            cols[f.name] = (frame + 1) * DT
        elif f.name in (S.DIVERGED, S.QD_CMD_OUTSIDE):
            cols[f.name] = np.zeros(len(run), bool)
        elif pa.types.is_string(f.type):
            cols[f.name] = np.broadcast_to(np.asarray(strings.get(f.name, ""), dtype=object), run.shape)
        elif pa.types.is_integer(f.type):
            cols[f.name] = run if f.name == S.TRIAL else np.zeros(len(run), int)
        else:
            cols[f.name] = np.zeros(len(run))
    arrays = [pa.array(v if pa.types.is_string(f.type) else np.asarray(v).astype(f.type.to_pandas_dtype()), f.type)
              for v, f in zip(cols.values(), S.RAW_SCHEMA)]
    return pa.Table.from_arrays(arrays, schema=S.RAW_SCHEMA)


@pytest.fixture(scope="module")
def run_file(quick_cfg, legs, trained_maps, tmp_path_factory):
    """A small raw log written as the evaluate stage writes one (streamed through ParquetSink)."""
    trials, res = small_runs(quick_cfg, legs, trained_maps)
    table = raw_table(trials, res)
    path = tmp_path_factory.mktemp("runs") / "shard_000.parquet"
    with ParquetSink(path, S.RAW_SCHEMA, {"g2p.experiment": "cyclical"}) as sink:
        sink.write(table.slice(0, 600))
        sink.write(table.slice(600))
        sink.close({"g2p.physics_steps": str(res.steps), "g2p.diverged": "[]"})
    return path, table


# --- Parquet ----------------------------------------------------------------------------------

def test_round_trip_keeps_rows_metadata_and_writer_options(run_file, tmp_path):
    path, table = run_file
    assert read_table(path).equals(table)
    assert read_meta(path) == {"g2p.experiment": "cyclical", "g2p.physics_steps": "1200", "g2p.diverged": "[]"}
    pf = pq.ParquetFile(path)
    assert pf.metadata.num_row_groups == 2 and pf.metadata.row_group(0).column(0).compression == "ZSTD"
    record = json.loads(pf.metadata.metadata[INTEGRITY_KEY.encode()])
    assert record["rows"] == 1200 and len(record["sha256"]) == 64
    # Extra writer options reach pyarrow; page checksums stay on whatever the caller passes.
    p = write_table(table, tmp_path / "plain.parquet", {"g2p.seed": "3"}, compression="none",
                    use_dictionary=False, write_page_checksum=False)
    col = pq.ParquetFile(p).metadata.row_group(0).column(S.RAW_SCHEMA.get_field_index(S.Q[0]))
    assert col.compression == "UNCOMPRESSED" and "RLE_DICTIONARY" not in col.encodings
    assert read_table(p, columns=[S.Q[0]]).column(0).equals(table[S.Q[0]])
    assert read_meta(p) == {"g2p.seed": "3"}


def test_a_damaged_data_page_is_refused_where_plain_pyarrow_reads_wrong_numbers(run_file, tmp_path):
    table = run_file[1]
    path = write_table(table, tmp_path / "shard_001.parquet", {"g2p.seed": "1"}, compression="none",
                       use_dictionary=False)
    col = pq.ParquetFile(path).metadata.row_group(0).column(S.RAW_SCHEMA.get_field_index(S.Q[0]))
    # Flip the sign bit of one stored q_hip value (float32, plain encoding, in the page's second half).
    offset = col.data_page_offset + col.total_compressed_size - 4 * 100 + 3
    flip(path, offset, b"\x80")
    silent = pq.read_table(path, columns=[S.Q[0]]).column(0).to_numpy()
    assert np.count_nonzero(silent != table[S.Q[0]].to_numpy()) == 1  # what an unverified reader sees
    with pytest.raises(CorruptArtifactError, match=refused(path)) as info:
        read_table(path, columns=[S.Q[0]])
    assert "data fails verification" in str(info.value)
    read_table(path, columns=[S.Q[1]])  # the other columns' pages are intact


def test_footer_metadata_and_missing_records_are_refused(run_file, tmp_path):
    path = tmp_path / "shard_002.parquet"
    path.write_bytes(run_file[0].read_bytes())
    data = path.read_bytes()
    at = data.rindex(b"g2p.physics_steps")  # the key; its value follows it in the footer
    path.write_bytes(data[:at] + data[at:].replace(b"1200", b"9200", 1))  # a same-length edit
    assert pq.read_metadata(path).metadata[b"g2p.physics_steps"] == b"9200"  # still a valid Parquet file
    for read in (read_meta, read_table, metrics_from_files):
        with pytest.raises(CorruptArtifactError, match=refused(path)):
            read([path] if read is metrics_from_files else path)
    plain = tmp_path / "foreign.parquet"
    pq.write_table(run_file[1], plain)
    with pytest.raises(CorruptArtifactError, match=rf"{plain}: it has no g2p.integrity record"):
        read_table(plain)
    with pytest.raises(FileNotFoundError, match="no such Parquet file"):
        read_table(tmp_path / "absent.parquet")


def test_filtered_reads_do_not_trust_footer_statistics(run_file, tmp_path):
    table = run_file[1]
    marked = table.set_column(table.schema.get_field_index(S.CONDITION_VALUE), S.CONDITION_VALUE,
                              pa.array(np.where(table[S.TRIAL].to_numpy() == 3, 12345.678, 0.5)))
    path = tmp_path / "shard_003.parquet"
    with ParquetSink(path, S.RAW_SCHEMA, {"g2p.seed": "1"}) as sink:
        sink.write(marked.slice(0, 900))
        sink.write(marked.slice(900))  # trial 3 is the second row group
        sink.close()
    # Damage the statistics of the second row group only: its max 12345.678 becomes 2.5.
    data = path.read_bytes()
    footer = len(data) - 8 - struct.unpack("<i", data[-8:-4])[0]
    old, new = struct.pack("<d", 12345.678), struct.pack("<d", 2.5)
    assert data[footer:].count(old) >= 1
    path.write_bytes(data[:footer] + data[footer:].replace(old, new))
    want = [(S.CONDITION_VALUE, ">", 1000.0)]
    assert pq.read_table(path, filters=want).num_rows == 0  # pruned away by pyarrow, silently
    got = read_table(path, columns=[S.TRIAL, S.Q[0]], filters=want)
    assert got.num_rows == 300 and set(got[S.TRIAL].to_pylist()) == {3}
    np.testing.assert_array_equal(got[S.Q[0]].to_numpy(), table[S.Q[0]].to_numpy()[900:])


def test_a_filtered_read_verifies_the_row_groups_it_drops(run_file, tmp_path):
    """A filtered read goes one row group at a time (memory: one group and the rows kept), and a
    damaged row group it keeps no row of still refuses the file."""
    table = run_file[1]
    path = tmp_path / "shard_004.parquet"
    with ParquetSink(path, S.RAW_SCHEMA, {"g2p.seed": "1"}) as sink:
        sink.write(table.slice(0, 900))
        sink.write(table.slice(900))  # trial 3 is the second row group
        sink.close()
    first = [(S.TRIAL, "in", sorted(set(table[S.TRIAL].to_numpy()[:900].tolist())))]
    got = read_table(path, columns=[S.TRIAL, S.Q[0]], filters=first)
    assert got.num_rows == 900
    np.testing.assert_array_equal(got[S.Q[0]].to_numpy(), table[S.Q[0]].to_numpy()[:900])
    none = read_table(path, columns=[S.Q[0]], filters=[(S.TRIAL, "=", -1)])
    assert none.num_rows == 0 and none.schema.names == [S.Q[0]]
    chunk = pq.ParquetFile(path).metadata.row_group(1).column(pq.ParquetFile(path).schema_arrow.get_field_index(S.Q[0]))
    data = bytearray(path.read_bytes())
    start = chunk.dictionary_page_offset if chunk.has_dictionary_page else chunk.data_page_offset
    at = start + chunk.total_compressed_size // 2  # inside the chunk's pages
    data[at] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(CorruptArtifactError, match=str(path)):
        read_table(path, columns=[S.TRIAL, S.Q[0]], filters=first)


def same_table(a: pa.Table, b: pa.Table) -> bool:
    """Equal schemas and values, NaN equal to NaN (metrics a task does not define are NaN)."""
    if not a.schema.equals(b.schema):
        return False
    for x, y in zip(a.columns, b.columns):
        if pa.types.is_floating(x.type):
            if not np.array_equal(x.to_numpy(), y.to_numpy(), equal_nan=True):
                return False
        elif x.to_pylist() != y.to_pylist():
            return False
    return True


def test_random_8_byte_flips_are_refused_or_change_nothing(run_file, tmp_path):
    """Issue 10 item 1: each of 200 random 8-byte XORs (100 anywhere in the file, 100 in its
    footer, which page checksums do not cover) is refused naming the file, or leaves the metrics
    identical."""
    clean, _ = run_file
    before = metrics_from_files([clean])
    assert before.num_rows == 4 and not any(before[S.DIVERGED].to_pylist())
    data = clean.read_bytes()
    footer = len(data) - 8 - struct.unpack("<i", data[-8:-4])[0]
    rng = np.random.default_rng(10)
    path = tmp_path / "shard_000.parquet"
    outcome = {("anywhere", "refused"): 0, ("anywhere", "same"): 0, ("footer", "refused"): 0, ("footer", "same"): 0}
    for i in range(200):
        where, lo = ("anywhere", 0) if i < 100 else ("footer", footer)
        path.write_bytes(data)
        flip(path, int(rng.integers(lo, len(data) - 8 + 1)), bytes(rng.integers(1, 256, 8, dtype=np.uint8)))
        try:
            after = metrics_from_files([path])
        except CorruptArtifactError as exc:
            assert str(exc).startswith(f"{path}: ") and "--forcerun" in str(exc), exc
            outcome[where, "refused"] += 1
            continue
        assert same_table(after, before), f"flip {i} changed the metrics silently"
        outcome[where, "same"] += 1
    # Most of the footer is thrift structure, the schema and the metadata: refused. A flip in a page
    # of a column the metrics do not read (activations, commands) changes nothing.
    assert outcome["footer", "refused"] >= 90 and outcome["anywhere", "refused"] >= 30, outcome
    assert outcome["anywhere", "same"] >= 10, outcome


# --- maps -------------------------------------------------------------------------------------

def safetensors_offsets(path) -> tuple[int, dict]:
    """(start of the data section, the header's tensor table) of a safetensors file."""
    raw = path.read_bytes()
    n = struct.unpack("<Q", raw[:8])[0]
    return 8 + n, json.loads(raw[8:8 + n])


def test_a_corrupted_map_is_refused_naming_file_and_array(trained_maps, tmp_path):
    path = trained_maps.save(tmp_path / "map_5s_seed0.safetensors")
    clean = path.read_bytes()
    start, header = safetensors_offsets(path)
    assert header["W1"]["dtype"] == "F64" and set(header["__metadata__"]) == {META_KEY}
    assert DIGEST_KEY in json.loads(header["__metadata__"][META_KEY])
    w1 = start + header["W1"]["data_offsets"][0]
    for k in range(10):  # a bit of the exponent of 10 weights (issue 10 item 2)
        flip(path, w1 + 8 * (3 * k) + 6, b"\x10")
    with pytest.raises(CorruptArtifactError, match=refused(path)) as info:
        MapBank.load(path)
    assert "array W1 differs from its stored SHA-256" in str(info.value)
    # A damaged header (the JSON) and a damaged metadata string are refused too.
    path.write_bytes(clean[:12] + b"\x00" + clean[13:])
    with pytest.raises(CorruptArtifactError, match=refused(path)) as info:
        MapBank.load(path)
    assert "cannot be read as safetensors" in str(info.value)
    at = clean.index(b'"g2p":"{') + 8
    path.write_bytes(clean[:at] + bytes([clean[at] ^ 1]) + clean[at + 1:])
    with pytest.raises(CorruptArtifactError, match=refused(path)):
        MapBank.load(path)
    # An edit of the metadata that still parses (a seed key 3 -> 4) is caught by its digest.
    tagged = trained_maps.select([0, 1])
    tagged.meta = {"seed_key": 3}
    raw = tagged.save(tmp_path / "tagged.safetensors").read_bytes()
    assert raw.count(b'seed_key\\": 3') == 1
    path.write_bytes(raw.replace(b'seed_key\\": 3', b'seed_key\\": 4'))
    with pytest.raises(CorruptArtifactError, match=refused(path)) as info:
        MapBank.load(path)
    assert "its g2p metadata differs from its stored SHA-256" in str(info.value)
    path.write_bytes(clean)
    back = MapBank.load(path)
    np.testing.assert_array_equal(back.W1, trained_maps.W1)


def test_the_same_map_bank_is_the_same_bytes_and_older_files_still_load(trained_maps, tmp_path):
    # safetensors writes its metadata map in no fixed order (a new hash seed per map): with two
    # entries, saving one bank again gave other bytes about every second time.
    first = trained_maps.save(tmp_path / "first.safetensors").read_bytes()
    for k in range(20):
        assert trained_maps.save(tmp_path / f"again{k}.safetensors").read_bytes() == first, k
    # a file of the earlier layout (metadata and digests as two entries) loads as before
    old = tmp_path / "two_entries.safetensors"
    write_unchecked(trained_maps, old, meta=trained_maps.meta)
    back = MapBank.load(old)
    assert back.meta == trained_maps.meta
    for a in _ARRAYS:
        np.testing.assert_array_equal(getattr(back, a), getattr(trained_maps, a), err_msg=a)


def write_unchecked(bank: MapBank, path, drop_digests: bool = False, meta: dict | None = None) -> None:
    """Write `bank` in the earlier two-entry layout (metadata, digests), without `save`'s validation."""
    from safetensors.numpy import save_file

    arrays = {a: np.ascontiguousarray(getattr(bank, a)) for a in _ARRAYS}
    text = json.dumps(meta or {}, sort_keys=True)
    entries = {META_KEY: text} | ({} if drop_digests else {DIGEST_KEY: json.dumps(_digests(arrays, text))})
    save_file(arrays, str(path), metadata=entries)


def test_zero_scale_and_misshapen_maps_are_refused(cfg, trained_maps, legs, tmp_path):
    bank = trained_maps.select([0])
    bank.x_scale[0, 2] = 0.0  # issue 10 item 3
    with pytest.raises(ValueError, match=r"array x_scale must be > 0 everywhere; map 0, input 2 is 0.0"):
        bank.save(tmp_path / "never.safetensors")
    assert not (tmp_path / "never.safetensors").exists()
    path = tmp_path / "zero_scale.safetensors"
    write_unchecked(bank, path)  # digests match: only the validation can refuse it
    with pytest.raises(CorruptArtifactError, match=rf"{path}: array x_scale must be > 0 everywhere; map 0, input 2"):
        MapBank.load(path)
    ref = kinematics(np.zeros((50, 2)) + [0.1, -0.5], DT)
    with pytest.raises(ValueError, match=r"maps \[0\] hold non-finite weights or input scaling, or x_scale <= 0"):
        simulate([Trial(ref, legs["in_air"], "open")], bank)
    cases = {
        "W2": lambda b: setattr(b, "W2", b.W2[:, :-1]),
        "b1": lambda b: setattr(b, "b1", np.zeros((2, b.hidden))),
        "x_mean": lambda b: b.x_mean.__setitem__((0, 1), np.inf),
        "n_iter": lambda b: setattr(b, "n_iter", b.n_iter.astype(float)),
        "x_min": lambda b: b.x_min.__setitem__((0, 1), b.x_max[0, 1] + 1.0),  # min above max
    }
    for name, breakit in cases.items():
        broken = trained_maps.select([0])
        breakit(broken)
        p = tmp_path / f"bad_{name}.safetensors"
        write_unchecked(broken, p)
        with pytest.raises(CorruptArtifactError, match=rf"{p}: array {name} "):
            MapBank.load(p)
    p = tmp_path / "no_digest.safetensors"
    write_unchecked(trained_maps, p, drop_digests=True)
    with pytest.raises(CorruptArtifactError, match=rf"{p}: it has no {DIGEST_KEY} array digests"):
        MapBank.load(p)


def test_predict_and_rows_forward_refuse_bad_input(trained_maps):
    x = np.zeros((5, 6))
    x[3, 4] = np.nan
    with pytest.raises(ValueError, match=r"MapBank.predict: x holds a non-finite value at index \(3, 4\)"):
        trained_maps.predict(x, np.zeros(5, int))
    with pytest.raises(ValueError, match=r"MapBank.predict: x holds a non-finite value at index \(1, 0, 0\)"):
        trained_maps.predict(np.where(np.arange(2)[:, None, None] == 1, np.inf, np.zeros((2, 3, 6))))
    with pytest.raises(ValueError, match=r"MapBank.predict: which must hold map indices in \[0, 1\], got values in \[0, 2\]"):
        trained_maps.predict(np.zeros((2, 6)), np.array([0, 2]))
    with pytest.raises(ValueError, match=r"MapBank.rows_forward: which must hold map indices in \[0, 1\]"):
        trained_maps.rows_forward(np.array([-1]))


# --- physical sanity --------------------------------------------------------------------------

def overflow_map() -> MapBank:
    """Finite weights whose output overflows to +inf once the desired hip angle turns positive
    (before: 1e308, which clipping alone would turn into a plausible activation of 1)."""
    bank = init_maps(1, [np.random.default_rng(0)], 15)
    for a in ("W1", "b1", "W2", "b2"):
        getattr(bank, a)[:] = 0.0
    bank.W1[0, 0, 0] = 200.0  # unit 0: a steep step on q_hip
    bank.b1[0, 1], bank.b1[0, 2:] = 50.0, -50.0  # unit 1 always on, the rest off
    bank.W2[0, :2, :] = 1e308
    return bank


def test_non_finite_map_outputs_flag_the_run(legs, in_tmp_dir):
    q = np.column_stack([np.where(np.arange(600) < 300, -0.5, 0.5), np.full(600, -0.5)])
    ref = kinematics(q, DT)
    trials = [Trial(ref, legs["in_air"], c, label=c, **GAINS) for c in ("open", "closed")]
    res = simulate(trials, overflow_map())
    for b in range(2):
        assert res.diverged[b] == "map output non-finite at step 300 (activations [inf, inf, inf])"
        assert np.all(res.activations[b][:300] == 1.0) and np.all(np.isnan(res.activations[b][300:]))
        assert np.all(np.isfinite(res.actual[b][:300])) and np.all(np.isnan(res.actual[b][300:]))


def test_angles_beyond_the_joint_range_flag_the_run(cfg, legs, in_tmp_dir):
    margin = cfg["plant"]["joint_range_margin"]
    spec = build_spec("in_air", cfg["plant"])
    spec.joint("knee").solref_limit = [0.5, 1.0]  # a limit too soft to stop the leg
    soft = Leg(spec.compile(), "in_air_soft_limit")
    bank = init_maps(1, [np.random.default_rng(0)], 15)
    for a in ("W1", "b1", "W2", "b2"):
        getattr(bank, a)[:] = 0.0
    bank.b2[0] = [1.0, 0.0, 0.0]  # muscle 0 fully on: the knee flexes to its limit and beyond
    ref = kinematics(np.zeros((800, 2)) + [0.5, -0.5], DT)
    res = simulate([Trial(ref, legs["in_air"], "open"), Trial(ref, soft, "open")], bank, joint_range_margin=margin)
    lo = legs["in_air"].model.joint("knee").range[0]
    assert res.diverged[0] is None and np.min(res.actual[0][:, 1]) < lo  # soft limit: past it, within the margin
    why = res.diverged[1]
    assert why.startswith("knee angle -") and f"outside its joint range [-1.5708, 0.0000] rad by more than {margin} rad" in why
    n = int(why.split(" at step ")[1].split()[0])
    assert float(why.split()[2]) < lo - margin <= res.actual[1][n - 1, 1]
    assert 0 < n < 800 and np.all(np.isnan(res.actual[1][n:])) and np.all(np.isfinite(res.actual[1][:n]))
    assert simulate([Trial(ref, soft, "open")], bank).diverged == [None]  # no margin given: no range check
    with pytest.raises(ValueError, match=r"joint_range_margin must be a finite number of rad >= 0, got -0.1"):
        simulate([Trial(ref, soft, "open")], bank, joint_range_margin=-0.1)


def test_an_evaluate_job_flags_a_run_past_the_joint_range_and_its_metrics_count_it(cfg, tmp_path, in_tmp_dir):
    """The pipeline's evaluate job gives the simulation plant.joint_range_margin: a run past it is
    marked diverged in its log and metrics row, not left for the metrics stage to refuse the
    whole log as damaged (the job once passed no margin)."""
    from g2p.experiments.evaluate import run_evaluate
    from g2p.experiments.spec import link_inertia, main_map_identity

    bank = init_maps(1, [np.random.default_rng(0)], cfg["map"]["hidden"])
    for a in ("W1", "b1", "W2", "b2"):
        getattr(bank, a)[:] = 0.0
    bank.b2[0] = [1.0, 0.0, 0.0]  # muscle 0 fully on: the knee flexes onto its (soft) limit and a little past
    bank.meta = main_map_identity(cfg, 0, link_inertia(cfg, "cyclical"))
    path = bank.save(tmp_path / "map0.safetensors")
    cfg["plant"]["joint_range_margin"] = 0.0
    out = run_evaluate(cfg, "cyclical", [0], [0], [str(path)], tmp_path / "runs.parquet")
    log = read_table(out, columns=[S.CONTROLLER, S.DIVERGED, S.DIVERGENCE_REASON])
    assert all(log[S.DIVERGED].to_pylist())
    assert {r.split(" at step ")[0].split()[0] for r in log[S.DIVERGENCE_REASON].to_pylist()} == {"knee"}
    assert set(log[S.CONTROLLER].to_pylist()) == {"open", "closed"}
    m = metrics_from_files([out], cfg, "cyclical")
    assert m.num_rows == 2 and all(m[S.DIVERGED].to_pylist())


@pytest.mark.parametrize("text, why", [
    ("BROKEN{", "it is not the calibration's JSON"),
    ('{"us_per_step": NaN, "steps": 100}', "us_per_step nan and steps 100"),
    ('{"us_per_step": -1e9, "steps": 100}', "us_per_step -1000000000.0"),
    ('{"us_per_step": 5.0, "steps": 0}', "us_per_step 5.0 and steps 0"),
    ('[5.0]', "us_per_step None"),
])
def test_a_damaged_calibration_is_refused_naming_the_file(tmp_path, text, why):
    from g2p.experiments.calibrate import read_calibration

    path = tmp_path / "calibration.json"
    path.write_text(text)
    with pytest.raises(CorruptArtifactError, match=rf"calibration.json: {why}.*--forcerun"):
        read_calibration(path)
    path.write_text('{"us_per_step": 5.9, "steps": 4000, "repeats": 3}')
    assert read_calibration(path)["us_per_step"] == 5.9
