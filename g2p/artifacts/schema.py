"""Column names of every Parquet artifact, defined once.

Raw run logs (one row per simulated frame, `RUN_KEYS + FRAME_KEYS + SIGNALS`):
    experiment   str    experiment name (conf/experiment/<name>.yaml)
    trial        int    task index within the experiment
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
    diverged     bool   the run diverged; its signal values are NaN from that point
Metrics (one row per run): RUN_KEYS + METRIC columns. Babbling: kinematics + activations.
"""

from __future__ import annotations

import pyarrow as pa

EXPERIMENT = "experiment"
TRIAL = "trial"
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

RUN_KEYS = (EXPERIMENT, TRIAL, CONTROLLER, CONDITION, CONDITION_VALUE, MAP, REFINEMENT, PLANT)
FRAME_KEYS = (FRAME_INDEX, TIMESTAMP)
SIGNALS = Q_DES + Q + ACT + QD_CMD + CHASSIS

RMSE_HIP = "rmse_hip"
RMSE_KNEE = "rmse_knee"
ERROR = "error"
N_FRAMES = "n_frames"
FORWARD_TRAVEL = "forward_travel"
CHASSIS_DROP = "chassis_drop"
METRICS = (RMSE_HIP, RMSE_KNEE, ERROR, N_FRAMES, FORWARD_TRAVEL, CHASSIS_DROP, DIVERGED, DIVERGENCE_REASON)

KINEMATICS = ("q_hip", "qd_hip", "qdd_hip", "q_knee", "qd_knee", "qdd_knee")

_RUN_TYPES = {
    EXPERIMENT: pa.string(),
    TRIAL: pa.int32(),
    CONTROLLER: pa.string(),
    CONDITION: pa.string(),
    CONDITION_VALUE: pa.float64(),
    MAP: pa.string(),
    REFINEMENT: pa.int32(),
    PLANT: pa.string(),
}

RAW_SCHEMA = pa.schema(
    [pa.field(k, t) for k, t in _RUN_TYPES.items()]
    + [pa.field(FRAME_INDEX, pa.int32()), pa.field(TIMESTAMP, pa.float64())]
    + [pa.field(c, pa.float64()) for c in SIGNALS]
    + [pa.field(DIVERGED, pa.bool_())]
)

METRICS_SCHEMA = pa.schema(
    [pa.field(k, t) for k, t in _RUN_TYPES.items()]
    + [pa.field(RMSE_HIP, pa.float64()), pa.field(RMSE_KNEE, pa.float64()), pa.field(ERROR, pa.float64()),
       pa.field(N_FRAMES, pa.int32()), pa.field(FORWARD_TRAVEL, pa.float64()), pa.field(CHASSIS_DROP, pa.float64()),
       pa.field(DIVERGED, pa.bool_()), pa.field(DIVERGENCE_REASON, pa.string())]
)

BABBLING_SCHEMA = pa.schema(
    [pa.field(FRAME_INDEX, pa.int32()), pa.field(TIMESTAMP, pa.float64())]
    + [pa.field(c, pa.float64()) for c in KINEMATICS]
    + [pa.field(c, pa.float64()) for c in ACT]
)
