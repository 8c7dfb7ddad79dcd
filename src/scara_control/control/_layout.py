"""Layout of a built-in controller for the compiled kernels, every constant defined once.

A controller is described by plain arrays (:class:`~scara_control.control.controllers.ControllerPack`):

* ``codes`` (N_CODES,) int64 at ``C_*``: the law (``LAW_*``), the surface
  (:mod:`.surfaces`), the reaching law (:mod:`.reaching`), the kind of its own dynamics model,
  the gravity and Coriolis compensation flags, and the defuzzifier (``FUZZY_*``);
* ``gains`` (N_CTRL_ROWS, 4): the reaching-law rows of :mod:`.reaching` first (their count is
  ``reaching.N_GAIN_ROWS``), then ``ROW_LAM``, ``ROW_KP``, ``ROW_KI``, ``ROW_KD``;
* ``mp``: the extended parameters of the controller's model (``N_EXT``, see the model kernels);
* the fuzzy rule base (:class:`~scara_control.control.fuzzy.PackedFuzzy`, with N, K1, K2).

Controller state (N_STATE,) float64, explicit and owned by the caller: the integral of ``e``
(``ST_I``), the previous ``e`` (``ST_EPREV``) and ``s`` (``ST_SPREV``), the super-twisting integral
``z`` (``ST_Z``), one (4,) block each, then the previous sample time and an "initialised" flag.

In the lane-major scratch of the simulator (:mod:`scara_control._lanes`) a controller occupies
``N_CB`` slots from a base slot: its gains, model parameters, fuzzy N, K1, K2 and state (the
per-run inputs), the measured ``q, qd`` it reads, and ``u, s, k`` it writes (``CB_*``).
"""

from __future__ import annotations

from scara_control.control import fuzzy, reaching
from scara_control.model import _kernels as dyn

__all__ = [
    "LAW_PID", "LAW_COMPUTED_TORQUE", "LAW_SMC",
    "C_LAW", "C_SURFACE", "C_REACH", "C_MODEL", "C_GRAVITY", "C_CORIOLIS", "C_FUZZY", "N_CODES",
    "ROW_LAM", "ROW_KP", "ROW_KI", "ROW_KD", "N_CTRL_ROWS",
    "ST_I", "ST_EPREV", "ST_SPREV", "ST_Z", "ST_TPREV", "ST_INIT", "N_STATE",
    "FUZZY_NONE", "FUZZY_WAVG", "FUZZY_CENTROID",
    "CB_GAINS", "CB_MP", "CB_FZ_N", "CB_FZ_K1", "CB_FZ_K2", "CB_STATE", "CB_QM", "CB_QDM", "CB_U", "CB_S", "CB_K",
    "N_CB",
]

# ------------------------------------------------------------------ control laws and codes
LAW_PID, LAW_COMPUTED_TORQUE, LAW_SMC = 0, 1, 2
C_LAW, C_SURFACE, C_REACH, C_MODEL, C_GRAVITY, C_CORIOLIS, C_FUZZY = range(7)
N_CODES = 7

# ------------------------------------------------------------------ gain rows: the reaching law's, then ours
ROW_LAM = reaching.N_GAIN_ROWS
ROW_KP = ROW_LAM + 1
ROW_KI = ROW_LAM + 2
ROW_KD = ROW_LAM + 3
N_CTRL_ROWS = ROW_KD + 1

# ------------------------------------------------------------------ controller state
ST_I = 0
ST_EPREV = ST_I + 4
ST_SPREV = ST_EPREV + 4
ST_Z = ST_SPREV + 4
ST_TPREV = ST_Z + 4
ST_INIT = ST_TPREV + 1
N_STATE = ST_INIT + 1

# ------------------------------------------------------------------ defuzzifiers (codes[C_FUZZY])
FUZZY_NONE = -1
FUZZY_WAVG = fuzzy.WEIGHTED_AVERAGE
FUZZY_CENTROID = fuzzy.CENTROID

# ------------------------------------------------------------------ lane slots (relative to the controller's base)
CB_GAINS = 0  # gains[row, j] at CB_GAINS + 4 row + j
CB_MP = CB_GAINS + 4 * N_CTRL_ROWS
CB_FZ_N = CB_MP + dyn.N_EXT
CB_FZ_K1 = CB_FZ_N + 4
CB_FZ_K2 = CB_FZ_K1 + 4
CB_STATE = CB_FZ_K2 + 4
CB_QM = CB_STATE + N_STATE  # measured q (input)
CB_QDM = CB_QM + 4  # measured qd (input)
CB_U = CB_QDM + 4  # commanded torque (output)
CB_S = CB_U + 4  # sliding variable (output; NaN for laws without one)
CB_K = CB_S + 4  # proportional reaching gain in use (output; NaN for laws without one)
N_CB = CB_K + 4
