"""The small campaign the sweep and Dask tests share (fast to compile: N_S 8,
N_int 4; k_p is a traced number, so both grid points share one program)."""

TINY = {
    "name": "tiny",
    "seed": 11,
    "scenarios": 6,
    "batch": 4,
    "scenario": {"planner": {"n_samples": 8, "n_int": 4}},
    "dispersions": {
        "chaser.r0": {"dist": "shell", "radius": [30.0, 60.0]},
        "target.q0": {"dist": "rotation"},
        "target.omega0": {"dist": "direction", "norm": [0.0087, 0.047]},
    },
    "sweep": {"guidance.k_p": [0.01, 0.02]},
}
