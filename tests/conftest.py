import os

# Determinism and fair timings: one BLAS/OpenMP thread in tests.
os.environ.setdefault("OMP_NUM_THREADS", "1")
