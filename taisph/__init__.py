"""taisph: a Taichi projection-ISPH wave flume for wave impact on horizontal plates (after Zheng et al. 2014)."""
from .version import __version__  # noqa: F401
from .backend import init  # noqa: E402
from .errors import (CapacityError, NonFiniteError, PairCapacityError, ParticleEscapeError,  # noqa: E402
                     PressureSolveError, RunawayError, SimulationError, TimeStepCollapseError)
from .kinds import Kind  # noqa: E402
from . import scenes  # noqa: E402
from .scene import (VARIANTS, FluidBlock, Fluid, Material, ForceGauge, Numerics, PressureProbe, Scene, Sensor,  # noqa: E402
                    SolidBox, Slope, SurgeFront, Tank, WaveMaker, DampingZone,
                    WaveGauge)


def __getattr__(name):
    # Taichi-backed pieces load on first use, so `import taisph` stays light and never initialises Taichi.
    if name == "Simulation":
        from .simulation import Simulation
        return Simulation
    if name == "study":   # parameter studies on Dask (taisph.studies)
        from .studies import study
        return study
    if name == "read_run":
        from .io import read_run
        return read_run
    raise AttributeError(f"module 'taisph' has no attribute {name!r}")
