"""Named errors for runs that go wrong.

Bad input raises `ValueError` (or `CapacityError`) before any compute. A run that goes wrong raises a subclass of
`SimulationError`, which carries the step, the simulated time and where (a particle index and position, a probe
name or a solver residual) so the message alone says what happened.
"""
from __future__ import annotations


class CapacityError(ValueError):
    """A preallocated capacity (particles, neighbour pairs) is too small for the scene."""


class SimulationError(RuntimeError):
    """A run stopped because its state became invalid. ``step`` and ``time`` say when."""

    def __init__(self, message: str, *, step: int, time: float, **where):
        self.step = step
        self.time = time
        self.where = where
        detail = ", ".join(f"{k}={v}" for k, v in where.items())
        super().__init__(f"{message} at step {step}, t = {time:.6g} s" + (f" ({detail})" if detail else ""))


class NonFiniteError(SimulationError):
    """A particle's position or velocity became NaN or infinite."""


class ParticleEscapeError(SimulationError):
    """A particle left the neighbour-search grid (it escaped the domain)."""


class TimeStepCollapseError(SimulationError):
    """The CFL time step fell under Numerics.dt_floor times its other limits: a particle ran away."""


class RunawayError(SimulationError):
    """A fluid particle ran faster than Numerics.speed_limit allows: a runaway long before it turns NaN."""


class PressureSolveError(SimulationError):
    """The pressure Poisson solve did not reach its tolerance within the iteration cap."""


class ParticleCapacityError(SimulationError, CapacityError):
    """The particle fields cannot hold the mirror ghosts that the symmetry plane needs."""


class PairCapacityError(SimulationError, CapacityError):
    """The neighbour list needs more pairs than were preallocated."""
