"""``SimOptions``: how a closed-loop run is integrated and when it is stopped - one object, one set
of defaults, shared by :func:`~scara_control.sim.simulate.simulate`,
:func:`~scara_control.sim.batch.simulate_batch` and the ``[simulation]`` table of a config.

What is simulated (plant, controller, reference, t_final, start, perturbations) is passed beside it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from scara_control._validation import check_finite, check_nonnegative, check_positive, plain_once, shown

__all__ = ["SimOptions", "INTEGRATORS", "RECORD_BYTES_PER_SAMPLE"]

INTEGRATORS = ("rk4", "euler", "adaptive")
"""Plant integrators: classical RK4 and explicit Euler with fixed steps ``dt``; "adaptive" is
scipy's DOP853 over each control interval (``rtol``, ``atol``; ``dt`` is its maximum step)."""

RECORD_BYTES_PER_SAMPLE = 8 * (1 + 8 * 4)
"""Memory of one recorded control sample: the time and eight (4,) float64 signals
(q, qd, q_ref, qd_ref, qdd_ref, u, s, k)."""


MAX_SUBSTEPS = 1e12
"""Most plant steps per control sample :class:`SimOptions` accepts (a ratio ``control_dt / dt``
beyond it is a typo; it would also not fit the step counters)."""


@dataclass(frozen=True)
class SimOptions:
    """Integration, sampling and stopping options of a simulation (SI units).

    Parameters
    ----------
    dt : float
        Plant integration step, s (the maximum step for ``integrator="adaptive"``).
    control_dt : float, optional
        Controller sample period, s, an integer multiple of ``dt``; the torque is held between
        samples (zero-order hold). Default: ``dt``.
    integrator : {"rk4", "euler", "adaptive"}
    t0 : float
        Start time, s.
    limit_margin : float or None
        Stop (status "diverged") when a joint leaves its range widened by this fraction of the
        range on each side; None disables the check.
    u_bound : float
        Stop when a commanded |u| exceeds this bound (N m or N).
    rtol, atol : float
        Tolerances of the adaptive integrator.
    max_steps : int
        Refuse a run that needs more plant integration steps than this (a typo such as
        ``t_final = 1e4`` or ``dt = 1e-12`` would otherwise run for hours).
    max_record_bytes : int
        Refuse a recorded run whose signals would need more memory than this
        (:data:`RECORD_BYTES_PER_SAMPLE` per control sample). Runs that keep only metrics
        (:func:`~scara_control.sim.batch.simulate_batch`) record nothing.
    """

    dt: float = 1e-4
    control_dt: float | None = None
    integrator: str = "rk4"
    t0: float = 0.0
    limit_margin: float | None = 0.25
    u_bound: float = 1e6
    rtol: float = 1e-10
    atol: float = 1e-12
    max_steps: int = 100_000_000
    max_record_bytes: int = 2 * 1024**3

    def __post_init__(self) -> None:
        dt = check_positive("dt", self.dt)
        object.__setattr__(self, "dt", dt)
        if self.control_dt is not None:
            cdt = check_positive("control_dt", self.control_dt)
            ratio = cdt / dt
            if not math.isfinite(ratio) or ratio > MAX_SUBSTEPS:
                raise ValueError(f"control_dt ({cdt:g} s) is {ratio:.3g} times dt ({dt:g} s), more than "
                                 f"{MAX_SUBSTEPS:.0e} plant steps per control sample; check control_dt and dt")
            n_sub = round(ratio)
            if n_sub < 1 or abs(n_sub * dt - cdt) > 1e-9 * cdt:
                raise ValueError(
                    f"control_dt ({cdt:g} s) must be an integer multiple of dt ({dt:g} s): the plant takes "
                    "whole integration steps between control samples"
                )
            object.__setattr__(self, "control_dt", cdt)
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {', '.join(INTEGRATORS)}, got {self.integrator!r}")
        object.__setattr__(self, "t0", check_finite("t0", self.t0))
        if self.limit_margin is not None:
            object.__setattr__(self, "limit_margin", check_nonnegative("limit_margin", self.limit_margin))
        object.__setattr__(self, "u_bound", check_positive("u_bound", self.u_bound))
        object.__setattr__(self, "rtol", check_positive("rtol", self.rtol))
        object.__setattr__(self, "atol", check_positive("atol", self.atol))
        for name in ("max_steps", "max_record_bytes"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                if isinstance(v, float) and v.is_integer() and v >= 1:
                    object.__setattr__(self, name, int(v))
                    continue
                raise ValueError(f"{name} must be a positive integer, got {shown(v)}")

    @property
    def sample_period(self) -> float:
        """The controller sample period, s (``control_dt``, or ``dt`` when it is not set)."""
        return self.dt if self.control_dt is None else self.control_dt

    @property
    def substeps(self) -> int:
        """Plant steps per control sample."""
        return int(round(self.sample_period / self.dt))

    def n_samples(self, t_final: float) -> int:
        """Control samples of a run from ``t0`` to ``t_final`` (the last one at or before t_final)."""
        return int(math.floor((t_final - self.t0) / self.sample_period + 1e-9)) + 1

    def replace(self, **changes: Any) -> SimOptions:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Every field, as plain data (for metadata and configs); every field is a number, a
        string or None, so this equals :func:`dataclasses.asdict`, without its deep copy."""
        return plain_once(self, "_plain", lambda: {f.name: getattr(self, f.name) for f in dataclasses.fields(self)})
