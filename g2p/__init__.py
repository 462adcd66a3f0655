"""g2p: General-to-Particular learning with kinematic feedback in a tendon-driven leg (MuJoCo).

Core: plant/ (the leg), babbling, tasks, inverse_map, training, control, simulate, metrics.
Pipeline stages: experiments/, analysis/, figures/, record/, report/ (driven by the Snakefile).
"""
