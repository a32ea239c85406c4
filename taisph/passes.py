"""The pass runner of a step: every pass (an operator, solver or integrator call) runs through
`PassRunner._run`, which then syncs to a mirror plane's ghosts the properties that the pass writes. What each
pass writes is declared once here (WRITES); what neighbour sums read at a ghost is taisph.mirror.CARRIED.
Mixed into taisph.stepper.Stepper, whose parts (particles, mirror, ghosts) it reads."""
from __future__ import annotations

import numpy as np
import taichi as ti

from .mirror import CARRIED

# The particle properties (taisph.particles) that each pass of a step writes, by the pass's name; a number is the
# position of an argument that is a property written too (density's `out`). `PassRunner._run` runs a pass and then
# hands a mirror plane's ghosts those of its writes that neighbour sums read (mirror.CARRIED), so the passes
# declare their outputs here once and no call site synchronises the ghosts by hand. With `PassRunner.audit_writes`
# every pass is checked against its entry (tests/unit/test_mirror.py).
WRITES = {
    "density": ("rho", "rho_fluid", 1),
    "fluid_correction": ("L",),
    "correction": ("L",),
    "viscous_acceleration": ("acc",),
    "predictor": ("x", "v", "x0", "v0"),
    "_move_paddle": ("x", "v"),
    "count_every_wall": ("unknown",),
    "classify": ("unknown", "p"),
    "zero_guess": ("p",),
    "extrapolate_guess": ("p", "p_prev"),
    "surface_values": ("p",),
    "assemble": (),
    "find_isolated": ("unknown", "p"),
    "solve": ("p",),
    "lag_gradient": (),
    "consistency_update": (),
    "solve_density": ("p",),
    "restore_pressure": ("p",),
    "pressure_acceleration": ("acc",),
    "keep_acc": (),
    "wall_contact": ("acc",),
    "particle_contact": ("acc",),
    "corrector": ("x", "v"),
    "wall_contact_displacement": (),
    "displace": ("x",),
    "damp": ("v",),
    "shift": ("x", "acc"),
}


class PassRunner:
    audit_writes = False   # check every pass's writes against WRITES (tests; it reads every field twice a pass)

    def _run(self, part, name: str, *args):
        """Run the pass `name` of `part` (an operator, solver or integrator, or the stepper), then sync to the
        ghosts the properties it writes (WRITES[name]) that neighbour sums read (mirror.CARRIED). Returns what the
        pass returns."""
        writes = WRITES[name]
        before = self._fields_now() if self.audit_writes else None
        result = getattr(part, name)(*args)
        names = [w if isinstance(w, str) else self._name_of(args[w]) for w in writes]
        if before is not None:
            self._audit(name, before, names)
        self.ghosts.sync(*[n for n in names if n in CARRIED])
        if before is not None and self.mirror is not None:
            stale = self.mirror.stale(CARRIED)
            if stale:
                raise AssertionError(f"after the pass {name!r} the ghosts' {stale} differ from their "
                                     f"sources': a later pass would read stale values")
        return result

    def _name_of(self, field) -> str:
        for name, f in vars(self.particles).items():
            if f is field:
                return name
        raise ValueError(f"a pass wrote a field that is no particle property ({field!r}): WRITES names properties")

    def _fields_now(self) -> dict:
        rows = int(self.particles.rows[None])
        return {name: f.to_numpy()[:rows] for name, f in vars(self.particles).items()
                if isinstance(f, (ti.Field, ti.MatrixField)) and f.shape == (self.particles.capacity,)}

    def _audit(self, name: str, before: dict, declared):
        after = self._fields_now()
        changed = {k for k in before if not np.array_equal(before[k], after[k], equal_nan=True)}
        if changed - set(declared):
            raise AssertionError(f"the pass {name!r} wrote {sorted(changed - set(declared))}, which WRITES does "
                                 f"not declare (it declares {list(declared)})")
