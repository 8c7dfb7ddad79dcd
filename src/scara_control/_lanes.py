"""Lane-major scratch arrays: how every compiled kernel of the closed loop addresses per-run data.

A *block* of ``L`` runs advances in lock-step. Each per-run quantity (a state component, a gain,
a metric accumulator) has a *slot* ``k``, and its value for run ``r`` of the block (its *lane*) sits
at ``W[k * L + r]`` of one flat float64 array ``W``. A loop ``for r in range(L)`` that reads and
writes slots of ``W`` touches consecutive addresses, from a single base pointer with constant
offsets once ``L`` is a compile-time constant: LLVM proves the iterations independent and
vectorises the loop across runs without runtime alias checks (and without global LLVM options).
The single-run kernel is the same code with ``L = 1``.

Rules for code inside a lane loop (so that it vectorises; see docs/performance.md): no calls
(use :mod:`scara_control._fastmath`), no conditional stores (compute both values and store the
selected one), branches only on values that are the same for every lane and constant at the
call site (dispatch on them outside the loop), boolean logic with ``&``, ``|`` (``and``, ``or``
are branches). The batch kernel runs its loops to a lane count derived from the size of ``W``
(``range(nl)``), with the constant stride ``L``: a trip count known at compile time is unrolled
before it is vectorised, and one unrelated to ``W`` leaves the indices unbounded.
"""

from __future__ import annotations

from scara_control._jit import njit

__all__ = ["at", "load4", "store4", "load13"]


@njit(forceinline=True)
def at(slot, L, r):
    """Index in ``W`` of slot ``slot`` of lane ``r`` in a block of ``L`` lanes."""
    return slot * L + r


@njit(forceinline=True)
def load4(W, L, r, slot):
    """Slots ``slot .. slot + 3`` of lane ``r`` (one value per joint), a 4-tuple."""
    return W[slot * L + r], W[(slot + 1) * L + r], W[(slot + 2) * L + r], W[(slot + 3) * L + r]


@njit(forceinline=True)
def store4(W, L, r, slot, v):
    """Write the 4-tuple ``v`` to slots ``slot .. slot + 3`` of lane ``r``."""
    W[slot * L + r] = v[0]
    W[(slot + 1) * L + r] = v[1]
    W[(slot + 2) * L + r] = v[2]
    W[(slot + 3) * L + r] = v[3]


@njit(forceinline=True)
def load13(W, L, r, slot):
    """Slots ``slot .. slot + 12`` of lane ``r``, a 13-tuple (a dynamics model's derived coefficients)."""
    return (W[slot * L + r], W[(slot + 1) * L + r], W[(slot + 2) * L + r], W[(slot + 3) * L + r],
            W[(slot + 4) * L + r], W[(slot + 5) * L + r], W[(slot + 6) * L + r], W[(slot + 7) * L + r],
            W[(slot + 8) * L + r], W[(slot + 9) * L + r], W[(slot + 10) * L + r], W[(slot + 11) * L + r],
            W[(slot + 12) * L + r])
