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
    """A particle left the neighbour-search grid other than as spray over the open top: it went through a wall
    or the bed (a leak), or a wall particle moved out."""


class WallReachError(SimulationError):
    """A fluid particle came nearer to a walled face than the clearance that the tank's walls were made for
    (Numerics.wall_particles "reachable" leaves out the layers beyond 2h of it)."""


class WaterLossError(SimulationError):
    """More of the water has left over the open top as spray than Numerics.spray_limit allows."""


class SprayWarning(UserWarning):
    """Spray left the domain over the open top: it is taken out of the computation and counted (the first time)."""


class TimeStepCollapseError(SimulationError):
    """The CFL time step fell under Numerics.dt_floor times its other limits: a particle ran away."""


class RunawayError(SimulationError):
    """A fluid particle ran faster than Numerics.speed_limit allows: a runaway long before it turns NaN."""


class PressureSolveError(SimulationError):
    """The pressure Poisson solve has no trustworthy answer: water cut off from every p = 0 particle (a singular
    system, found before the solve), CG did not reach its tolerance (the cap, stagnation, breakdown, or a true
    residual b - A p that does not confirm the recurrence's), or the answer lies outside the physical bound."""


class ResultError(SimulationError):
    """A quantity a run writes as a result (a probe, sensor, force or gauge reading) is non-finite or absurd."""


class ParticleCapacityError(SimulationError, CapacityError):
    """The particle fields cannot hold the mirror ghosts that the symmetry plane needs."""


class PairCapacityError(SimulationError, CapacityError):
    """The neighbour list needs more pairs than were preallocated."""
