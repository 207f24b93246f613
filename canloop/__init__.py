"""canloop: a CAN-in-the-loop bench for path-following controllers against an FMI plant."""

import os as _os

# The bench's linear algebra is on tiny matrices (LQR, MPC: <= 200 x 200); BLAS worker
# threads only contend with the loop (measured: MPC step median 45 ms with OpenBLAS threads on
# a loaded 2-core machine, 1 ms with one). Set before numpy is first imported; an explicit
# setting in the environment wins.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_name, "1")

# python-can imports asammdf (pandas, pyarrow, sympy) at `import can`: ~2 s on every process
# start. Deferred until an .mf4 file is opened (core/lazy_mf4.py).
from core import lazy_mf4 as _lazy_mf4  # noqa: E402

_lazy_mf4.install()

__version__ = "0.1.0"
