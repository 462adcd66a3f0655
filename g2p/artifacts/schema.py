"""Column names of every Parquet artifact, defined once.

Raw run logs (one row per simulated frame, `RUN_KEYS + FRAME_KEYS + SIGNALS`; a run two experiments
share is stored once, in the shard of the experiment that computes it, and read as the other's
too through `g2p.artifacts.runs.read_runs`):
    experiment   str    experiment name (conf/experiment/<name>.yaml)
    trial        int    task index within the experiment (the same task for every learner)
    learner      int    which learner's map ran: 0..main_map.learners-1 in evaluation experiments
                        (each an independently babbled map); the trial itself in refinement ones
    controller   str    "open" or "closed"
    condition    str    closed-loop sweep point, e.g. "delay=4"; "" when none
    condition_value float  the sweep value (NaN when none)
    map          str    which inverse map ran, e.g. "main", "ol_map", "cl_map"
    refinement   int    refinement index for learning studies; 0 for a freshly trained map
    plant        str    plant variant
    frame_index  int    step index within the run, from 0
    timestamp    float  simulation time of the frame, s (after the step)
    q_des_hip, q_des_knee     desired angles, rad
    q_hip, q_knee             actual angles after the step, rad
    act_0, act_1, act_2       activations applied (0..1)
    qd_cmd_hip, qd_cmd_knee   commanded velocities (closed loop: corrected; open: desired), rad/s
    chassis_x, chassis_z      chassis position, m (x: forward travel on the gantry)
    qd_cmd_outside_training bool  a joint's commanded velocity lies outside that velocity's range in
                        the data of the map's last fit (the map extrapolates at this frame)
    diverged     bool   the run diverged or was invalid; its signal values are NaN from that point
    divergence_reason str  why ("" for a valid run)
Metrics (one row per run): RUN_KEYS + METRIC columns. Babbling: kinematics + activations.
"""

from __future__ import annotations

import pyarrow as pa

EXPERIMENT = "experiment"
TRIAL = "trial"
LEARNER = "learner"
CONTROLLER = "controller"
CONDITION = "condition"
CONDITION_VALUE = "condition_value"
MAP = "map"
REFINEMENT = "refinement"
PLANT = "plant"
FRAME_INDEX = "frame_index"
TIMESTAMP = "timestamp"
DIVERGED = "diverged"
DIVERGENCE_REASON = "divergence_reason"

Q_DES = ("q_des_hip", "q_des_knee")
Q = ("q_hip", "q_knee")
ACT = ("act_0", "act_1", "act_2")
QD_CMD = ("qd_cmd_hip", "qd_cmd_knee")
CHASSIS = ("chassis_x", "chassis_z")
QD_CMD_OUTSIDE = "qd_cmd_outside_training"

RUN_KEYS = (EXPERIMENT, TRIAL, LEARNER, CONTROLLER, CONDITION, CONDITION_VALUE, MAP, REFINEMENT, PLANT)
FRAME_KEYS = (FRAME_INDEX, TIMESTAMP)
SIGNALS = Q_DES + Q + ACT + QD_CMD + CHASSIS

RMSE_HIP = "rmse_hip"
RMSE_KNEE = "rmse_knee"
ERROR = "error"
N_FRAMES = "n_frames"
FORWARD_TRAVEL = "forward_travel"
CHASSIS_DROP = "chassis_drop"
TASK_PERIOD = "task_period"          # s, the task's cycle period (NaN for tasks without one)
HOLD_ERROR = "hold_error"            # rad, the error over the run's last experiment.<name>.hold_window s
BELOW_STANDING = "below_standing"    # m, standing chassis height at the final desired angles - final chassis z
COLLAPSED = "collapsed"              # below_standing > experiment.<name>.collapse_drop
OUTSIDE_TRAINING = "outside_training"  # fraction of frames whose commanded velocity the map never saw in its fit
METRICS = (RMSE_HIP, RMSE_KNEE, ERROR, N_FRAMES, FORWARD_TRAVEL, CHASSIS_DROP, TASK_PERIOD, HOLD_ERROR, BELOW_STANDING,
           COLLAPSED, OUTSIDE_TRAINING, DIVERGED, DIVERGENCE_REASON)

KINEMATICS = ("q_hip", "qd_hip", "qdd_hip", "q_knee", "qd_knee", "qdd_knee")

_RUN_TYPES = {
    EXPERIMENT: pa.string(),
    TRIAL: pa.int32(),
    LEARNER: pa.int32(),
    CONTROLLER: pa.string(),
    CONDITION: pa.string(),
    CONDITION_VALUE: pa.float64(),
    MAP: pa.string(),
    REFINEMENT: pa.int32(),
    PLANT: pa.string(),
}

SIGNAL_TYPE = pa.float32()  # every signal column of the raw log (a value beyond its range flags the run)

RAW_SCHEMA = pa.schema(
    [pa.field(k, t) for k, t in _RUN_TYPES.items()]
    + [pa.field(FRAME_INDEX, pa.int32()), pa.field(TIMESTAMP, pa.float64())]
    # Signals are stored as float32 (1e-7 rad resolution): raw logs of every run stay a
    # fraction of the size, and metrics are computed from these stored values only.
    + [pa.field(c, SIGNAL_TYPE) for c in SIGNALS]
    + [pa.field(QD_CMD_OUTSIDE, pa.bool_()), pa.field(DIVERGED, pa.bool_()), pa.field(DIVERGENCE_REASON, pa.string())]
)

# How raw logs are encoded (Parquet's own encodings; nothing is dropped): float signals split
# by byte stream (their exponent bytes then compress well under zstd), run keys dictionary
# encoded (one value per run), frame indices delta encoded, zstd at level 3 (-0.9 to -1.7 %
# against Arrow's default 1 for +4 % write time; level 4: -0.4 to -0.7 % more for +6 %; level 6:
# +40 % write time). With the runs two experiments share stored once (g2p.artifacts.runs): 13.8
# bytes per frame over the default study (14.0 at level 1; 27 with plain zstd). Measured, not
# taken: bigger row groups or data pages, no gain; Parquet has no delta encoding for floats, which
# is what the rest would take (a bit-pattern delta of the float32 signals: -13 %, but columns no
# reader sees as floats).
RAW_WRITE_OPTIONS = {
    "compression": "zstd",
    "compression_level": 3,
    "use_dictionary": [EXPERIMENT, TRIAL, LEARNER, CONTROLLER, CONDITION, CONDITION_VALUE, MAP, REFINEMENT, PLANT,
                       QD_CMD_OUTSIDE, DIVERGED, DIVERGENCE_REASON],
    "column_encoding": {TIMESTAMP: "BYTE_STREAM_SPLIT", FRAME_INDEX: "DELTA_BINARY_PACKED",
                        **{c: "BYTE_STREAM_SPLIT" for c in SIGNALS}},
}

METRICS_SCHEMA = pa.schema(
    [pa.field(k, t) for k, t in _RUN_TYPES.items()]
    + [pa.field(RMSE_HIP, pa.float64()), pa.field(RMSE_KNEE, pa.float64()), pa.field(ERROR, pa.float64()),
       pa.field(N_FRAMES, pa.int32()), pa.field(FORWARD_TRAVEL, pa.float64()), pa.field(CHASSIS_DROP, pa.float64()),
       pa.field(TASK_PERIOD, pa.float64()), pa.field(HOLD_ERROR, pa.float64()), pa.field(BELOW_STANDING, pa.float64()),
       pa.field(COLLAPSED, pa.bool_()), pa.field(OUTSIDE_TRAINING, pa.float64()), pa.field(DIVERGED, pa.bool_()),
       pa.field(DIVERGENCE_REASON, pa.string())]
)

BABBLING_SCHEMA = pa.schema(
    [pa.field(FRAME_INDEX, pa.int32()), pa.field(TIMESTAMP, pa.float64())]
    + [pa.field(c, pa.float64()) for c in KINEMATICS]
    + [pa.field(c, pa.float64()) for c in ACT]
)

# Loss curves of the refine stage's refits (data/training/<experiment>/shard_NNN.parquet), one
# row per (learner, map, refinement, epoch); refinement 0 is the initial training.
EPOCH, LOSS, SAMPLES = "epoch", "loss", "samples"
LOSS_SCHEMA = pa.schema([
    pa.field(EXPERIMENT, pa.string()), pa.field(TRIAL, pa.int32()), pa.field(CONDITION, pa.string()),
    pa.field(MAP, pa.string()), pa.field(REFINEMENT, pa.int32()), pa.field(EPOCH, pa.int32()),
    pa.field(LOSS, pa.float64()), pa.field(SAMPLES, pa.int64()),
])

# Paired statistics of two (controller, map) inputs (data/stats/<experiment>.parquet), one row
# per (pair, refinement, test); written by g2p.analysis.stats.
METRIC = "metric"
PAIR_ID = "pair_id"
LAST_REFINEMENT = "last_refinement"
INPUT_A, INPUT_B = "input_a", "input_b"
CONTROLLER_A, MAP_A, CONTROLLER_B, MAP_B = "controller_a", "map_a", "controller_b", "map_b"
N_PAIRS, N_DROPPED, DROPPED = "n", "n_dropped", "dropped"
MEAN_A, MEAN_B, MEAN_DIFFERENCE = "mean_a", "mean_b", "mean_difference"
TEST, STATISTIC, P_VALUE, ALPHA, SIGNIFICANT = "test", "statistic", "p_value", "alpha", "significant"
EFFECT_SIZE_NAME, EFFECT_SIZE = "effect_size_name", "effect_size"
CI_LEVEL, CI_LOW, CI_HIGH, N_BOOT = "ci_level", "ci_low", "ci_high", "n_boot"
LOWER, OUTCOME = "lower", "outcome"

STATS_SCHEMA = pa.schema(
    [pa.field(EXPERIMENT, pa.string()), pa.field(METRIC, pa.string()), pa.field(PAIR_ID, pa.string()),
     pa.field(REFINEMENT, pa.int32()), pa.field(LAST_REFINEMENT, pa.bool_()),
     pa.field(INPUT_A, pa.string()), pa.field(INPUT_B, pa.string()),
     pa.field(CONTROLLER_A, pa.string()), pa.field(MAP_A, pa.string()),
     pa.field(CONTROLLER_B, pa.string()), pa.field(MAP_B, pa.string()),
     pa.field(N_PAIRS, pa.int32()), pa.field(N_DROPPED, pa.int32()), pa.field(DROPPED, pa.string()),
     pa.field(MEAN_A, pa.float64()), pa.field(MEAN_B, pa.float64()), pa.field(MEAN_DIFFERENCE, pa.float64()),
     pa.field(TEST, pa.string()), pa.field(STATISTIC, pa.float64()), pa.field(P_VALUE, pa.float64()),
     pa.field(ALPHA, pa.float64()), pa.field(SIGNIFICANT, pa.bool_()),
     pa.field(EFFECT_SIZE_NAME, pa.string()), pa.field(EFFECT_SIZE, pa.float64()),
     pa.field(CI_LEVEL, pa.float64()), pa.field(CI_LOW, pa.float64()), pa.field(CI_HIGH, pa.float64()),
     pa.field(N_BOOT, pa.int32()), pa.field(LOWER, pa.string()), pa.field(OUTCOME, pa.string())]
)

# One row per (seed, claim) of the reproduction report (data/robustness/seed_<s>/claims.parquet),
# written by g2p.report.robustness; `value` is the claim's headline number in `units`.
CLAIM_ID, CLAIM_TITLE, SEED, VERDICT = "claim_id", "title", "seed", "verdict"
VALUE, VALUE_LABEL, UNITS = "value", "value_label", "units"
N_CHECKS, N_PASS, N_POINT, N_FAIL, N_NA, N_DIVERGED = "n_checks", "n_pass", "n_point", "n_fail", "n_na", "n_diverged"
REASON = "reason"

CLAIMS_SCHEMA = pa.schema(
    [pa.field(CLAIM_ID, pa.string()), pa.field(CLAIM_TITLE, pa.string()), pa.field(SEED, pa.int64()),
     pa.field(VERDICT, pa.string()), pa.field(VALUE, pa.float64()), pa.field(CI_LOW, pa.float64()),
     pa.field(CI_HIGH, pa.float64()), pa.field(UNITS, pa.string()), pa.field(VALUE_LABEL, pa.string()),
     pa.field(N_CHECKS, pa.int32()), pa.field(N_PASS, pa.int32()), pa.field(N_POINT, pa.int32()),
     pa.field(N_FAIL, pa.int32()), pa.field(N_NA, pa.int32()), pa.field(N_DIVERGED, pa.int32()),
     pa.field(REASON, pa.string())]
)
