"""The work that uses the env and the agents together: the benchmark, the paper reproduction and
the training library, with small shared utilities.

| package      | what it does                                                            |
|--------------|-------------------------------------------------------------------------|
| ``benchmark``| ``evaluate.py``: the head-to-head runner, report, figures, command line |
| ``paper``    | the reproduction of Fu et al. (2019): runs, continuous references,      |
|              | verdicts, figures (``evaluate.py --reproduce-paper``)                   |
| ``training`` | ``train.py``: configs, SB3 environments, callbacks, checkpoints         |
| ``util``     | atomic writes and provenance (package versions, git commit)             |
"""

import os

# One OpenBLAS thread unless the user chose otherwise. Every matrix here is small (the MPC's QP
# and the Kalman filters are at most tens of rows), where OpenBLAS's extra threads only spin: on
# the 2-core machine with other work running, one canonical mpc episode on mariner-slowdown took
# 118 s with the default threads and 6.1 s with one. This runs before numpy loads because
# train.py, evaluate.py and ``python -m shipcourse...`` import this package first.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
