# The inverse map: kinematics row (6) -> 3 activations, trained like scikit-learn's
# MLPRegressor defaults (Adam, squared error, L2, tolerance-based stopping).
hidden: 15
activation: logistic
learning_rate: 1.0e-3
batch_size: 200
alpha: 1.0e-4          # L2 penalty
max_epochs: 200
tol: 1.0e-4
n_iter_no_change: 10
beta1: 0.9
beta2: 0.999
epsilon: 1.0e-8
standardize: false     # the published runs feed raw kinematics
dtype: float32         # float32 is faster on CPU; float64 reproduces scikit-learn to rounding
kernel: torch          # torch: the batched torch steps. fused: one C call per epoch (g2p/kernel/epoch.c,
                       # compiled on first use; needs a C compiler), the same bits on every CPU, refits
                       # 1.5-2.5x faster; it rounds differently, which moves the verdicts of claims 4 and
                       # 11 (README, "The training kernel"), so the default stays the published baseline's
