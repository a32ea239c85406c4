"""Scenes are validated on construction with errors that say what is wrong and what would be right, and they
round-trip through JSON."""
import pytest

from taisph import FluidBlock, Numerics, PressureProbe, Scene, SolidBox, Tank, WaveGauge, scenes
from taisph.errors import CapacityError
from taisph.geometry import build_particles


def base(**kw):
    args = dict(name="t", dim=2, dx=0.05, tank=Tank((0, 0), (1, 1)), fluid=(FluidBlock((0, 0), (1, 0.5)),))
    args.update(kw)
    return Scene(**args)


@pytest.mark.parametrize("dim", [2, 3])
def test_named_scene_round_trips_through_json(dim):
    sc = scenes.hydrostatic(dim=dim, dx=0.05, variant="standard", courant=0.15)
    back = Scene.from_json(sc.to_json())
    assert back == sc
    assert back.numerics.variant == "standard" and back.probes[0].name == "bed"


@pytest.mark.parametrize("bad,match", [
    (dict(dx=0.0), "dx=0.0 must be a positive spacing"),
    (dict(dx=-0.01), "positive spacing"),
    (dict(dim=4), "dim=4 must be 2 or 3"),
    (dict(t_end=0), "t_end"),
    (dict(fluid=(FluidBlock((0, 0), (1.2, 0.5)),)), "outside the tank interior"),
    (dict(fluid=(FluidBlock((0, 0), (1, 0.5)),), solids=(SolidBox((0.4, 0.2), (0.6, 0.3)),)), "overlaps solids"),
    (dict(dx=0.3), "under 4 dx"),
    (dict(tank=Tank((0, 0), (1.02, 1))), "1.02 m along x, 20.400000 spacings of dx = 0.05 m.*1 or 1.05 m"),
    (dict(tank=Tank((0, 0), (1 - 1e-7, 1))), "19.999998 spacings.*0.95 or 1 m"),   # short by 1e-7: a whole gap
    (dict(dim=3, tank=Tank((0, 0, 0), (1, 0.33, 1)), fluid=(FluidBlock((0, 0, 0), (1, 0.33, 0.5)),)),
     "0.33 m along y.*a gap the water collapses into"),
    (dict(fluid=(FluidBlock((0, 0), (1, 0.06)),)), "too coarse to resolve"),
    (dict(probes=(PressureProbe("bed", (2.0, 0.0)),)), "outside the tank interior"),
    (dict(probes=(PressureProbe("a", (0.5, 0.0)), PressureProbe("a", (0.2, 0.0)))), "unique"),
    (dict(fluid=(FluidBlock((0, 0, 0), (1, 1, 0.5)),)), "3D but the scene is 2D"),
    (dict(gauges=(WaveGauge("g", (1.5,)),)), "outside the tank's horizontal extent"),
    (dict(gauges=(WaveGauge("g", (0.5, 0.5)),)), "horizontal coordinate"),
    (dict(probes=(PressureProbe("a", (0.5, 0.0)),), gauges=(WaveGauge("a", (0.5,)),)), "unique"),
])
def test_bad_scene_raises_a_clear_value_error(bad, match):
    with pytest.raises(ValueError, match=match):
        base(**bad)


def test_a_dam_break_whose_spacing_does_not_divide_its_tank_is_refused():
    with pytest.raises(ValueError, match=r"a / 14.6000: the tank's 4a = 0.584 m .* a / 15"):
        scenes.dam_break(dx=0.01)
    assert scenes.dam_break(dx=0.146 / 15).tank.size[0] == pytest.approx(0.584)


def test_a_run_file_scene_with_a_gap_still_reads_and_says_so():
    """Run files written before the whole-dx rule (2026-12-15) read back with check_lattice=False (read_run
    does so and warns); building such a scene afresh is refused."""
    good = base(tank=Tank((0, 0), (1, 1)))
    text = good.to_json().replace('"hi": [1, 1]', '"hi": [1.02, 1]').replace('"hi": [1.0, 1.0]', '"hi": [1.02, 1.0]')
    assert "1.02" in text
    with pytest.raises(ValueError, match="1.02 m along x"):
        Scene.from_json(text)
    old = Scene.from_json(text, check_lattice=False)
    assert "20.4" in old.lattice_problem() and good.lattice_problem() is None
    with pytest.raises(ValueError, match="1.02 m along x"):   # the flag does not leak out of from_json
        Scene.from_json(text)


@pytest.mark.parametrize("bad,match", [
    (lambda: Tank((0, 0), (0, 1)), "hi must be greater than lo"),
    (lambda: Tank((0, 0), (-1, 1)), "size along axis 0"),
    (lambda: Numerics(variant="magic"), "kernel_gradient='magic' is not known"),
    (lambda: Numerics(courant=5.0), "courant"),
    (lambda: Numerics(cg_tol=0.0), "cg_tol"),
    (lambda: Numerics(pressure_gradient="sym"), "pressure_gradient='sym' is not known"),
    (lambda: Numerics(wall_rows="mirror"), "wall_rows"),
    (lambda: Numerics(pressure_guess="last"), "pressure_guess=.last. is not known: choose one of previous"),
    (lambda: Numerics(shifting=-1), "shifting"),
    (lambda: Numerics(neighbour_list="octree"), "neighbour_list='octree' is not known: choose one of verlet, direct"),
    (lambda: Numerics(pair_room=0.9), r"pair_room=0.9 must be in \[1, 10\]"),
    (lambda: PressureProbe("bed probe", (0, 0)), "plain identifier"),
    (lambda: FluidBlock((0, float("nan")), (1, 1)), "non-finite"),
])
def test_bad_parts_raise_clear_value_errors(bad, match):
    with pytest.raises(ValueError, match=match):
        bad()


def test_capacity_is_checked_before_generating_particles():
    sc = scenes.hydrostatic(dim=3, dx=0.001, max_particles=1000)
    with pytest.raises(CapacityError, match="max_particles"):
        build_particles(sc)


def test_a_scene_from_another_version_gives_a_clear_error():
    import json
    d = json.loads(scenes.hydrostatic(dx=0.1).to_json())
    d["numerics"]["a_future_option"] = "x"
    with pytest.raises(ValueError, match=r"numerics has unknown fields \['a_future_option'\]: written by another"):
        Scene.from_dict(d)
    d = json.loads(scenes.hydrostatic(dx=0.1).to_json())
    d["material"]["colour"] = "blue"
    with pytest.raises(ValueError, match="material has unknown fields"):
        Scene.from_dict(d)


def test_a_scene_written_before_a_numerics_field_existed_keeps_its_runs_physics():
    """Fields added since: plate_contact (before it a plate took wall_contact's margin), plate_top_contact
    (before it plate_contact held every plate face), speed_limit (no guard), surface_pressure (p = 0 at the
    free surface) and cg_stop (the relative residual alone) read back as the run had them, not as today's defaults; a scene written today reads back
    unchanged."""
    import json
    d = json.loads(scenes.hydrostatic(dx=0.1).to_json())
    today = Scene.from_dict(d).numerics
    assert today == scenes.hydrostatic(dx=0.1).numerics
    for name in ("plate_contact", "plate_top_contact", "speed_limit", "surface_pressure", "cg_stop"):
        del d["numerics"][name]
    old = Scene.from_dict(d).numerics
    assert (old.plate_contact, old.plate_top_contact, old.speed_limit) == (today.wall_contact, today.wall_contact, 0.0)
    assert today.cg_stop == "physical" and old.cg_stop == "relative"   # CG stopped on cg_tol alone then
    plate = json.loads(scenes.plate_impact(dim=2, dx=0.1).to_json())
    assert Scene.from_dict(plate).numerics.surface_pressure == "half_spacing"   # the projection's plate setting
    del plate["numerics"]["surface_pressure"]
    assert Scene.from_dict(plate).numerics.surface_pressure == "zero"
    d["numerics"]["plate_contact"] = 0.0
    old = Scene.from_dict(d).numerics
    assert (old.plate_contact, old.plate_top_contact) == (0.0, 0.0)


def test_plate_scene_round_trips_through_json():
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sc = scenes.plate_impact(dim=3, dx=0.1, symmetry=True, preset="density_source")
    assert Scene.from_json(sc.to_json()) == sc


def test_a_block_two_spacings_thick_in_floating_point_is_accepted():
    """0.6 - 0.4 = 0.19999999999999996 m is 2 dx at dx = 0.1 m, not under it: the thickness rule allows
    round-off, as the solids' does (found by the guard fuzz)."""
    sc = Scene(name="thin", dim=2, dx=0.1, tank=Tank((0, 0), (0.8, 1.0)), fluid=(FluidBlock((0, 0.4), (0.8, 0.6)),))
    assert sc.fluid[0].size[1] < 0.2
    with pytest.raises(ValueError, match="thin"):
        Scene(name="thin", dim=2, dx=0.1, tank=Tank((0, 0), (0.8, 1.0)), fluid=(FluidBlock((0, 0.4), (0.8, 0.55)),))


def test_the_marrone_dam_break_scene_has_its_sensors_on_the_far_wall_and_refuses_a_dx_off_the_column():
    import math

    sc = scenes.dam_break_wall(dx=0.6 / 40)
    length = sc.tank.hi[0]
    assert abs(length - 5.366 * 0.6) <= 0.5 * sc.dx + 1e-12      # 5.366 H, rounded to whole spacings
    assert sc.tank.size[0] / sc.dx == pytest.approx(round(sc.tank.size[0] / sc.dx), abs=1e-9)
    assert sc.fluid[0].hi == pytest.approx((1.2, 0.6))
    assert [p.name for p in sc.probes] == ["P1", "P2", "P3", "P4"]
    assert [p.position for p in sc.probes] == [pytest.approx((length, z)) for z in (0.006, 0.03, 0.06, 0.16)]
    assert sc.t_end == pytest.approx(7.0 / math.sqrt(9.81 / 0.6))
    with pytest.raises(ValueError, match="no whole number of spacings"):
        scenes.dam_break_wall(dx=0.6 / 40.5)
    with pytest.raises(ValueError, match="2D case"):
        scenes.dam_break_wall(dim=3)
    with pytest.raises(ValueError, match="source="):
        scenes.dam_break_wall(source="implicit")


def test_the_sure_ratio_of_density_open_may_not_exceed_the_density_ratio():
    with pytest.raises(ValueError, match="free_surface_sure_ratio=0.995 must not exceed free_surface_ratio=0.99"):
        scenes.hydrostatic(free_surface="density_open", free_surface_sure_ratio=0.995)
    assert scenes.hydrostatic(free_surface="density_open").numerics.free_surface_sure_ratio == 0.9


def test_every_numerics_field_but_the_preset_is_in_exactly_one_group():
    from dataclasses import fields as dc_fields
    from taisph.scene import NUMERICS_GROUPS
    grouped = [f for members in NUMERICS_GROUPS.values() for f in members]
    assert len(grouped) == len(set(grouped))
    assert set(grouped) == {f.name for f in dc_fields(Numerics)} - {"preset"}
    n = Numerics.from_preset("zheng2014", cg_tol=1e-8)
    for name, members in NUMERICS_GROUPS.items():
        g = getattr(n, name)
        assert g == n.group(name) and g.asdict() == {f: getattr(n, f) for f in members}
    assert n.pressure.cg_tol == 1e-8 and n.pressure.source == "density"
    with pytest.raises(AttributeError, match="read-only"):
        n.pressure.cg_tol = 1.0
    with pytest.raises(AttributeError, match="holds"):
        n.pressure.courant
    with pytest.raises(ValueError, match="the groups are"):
        n.group("solver")


def test_old_names_still_build_and_read_back():
    """NUMERICS_ALIASES: `variant` is the old name of kernel_gradient, in Numerics(...), from_preset, the scenes'
    keyword and run files written before the rename; `Fluid` the old name of the material class."""
    import dataclasses

    from taisph import scenes
    from taisph.scene import Fluid, Material
    assert Numerics(variant="standard").kernel_gradient == "standard"
    assert Numerics(kernel_gradient="standard").variant == "standard"
    assert Numerics.from_preset("zheng2014", variant="standard").kernel_gradient == "standard"
    assert scenes.hydrostatic(dim=2, dx=0.1, variant="standard").numerics.kernel_gradient == "standard"
    assert scenes.hydrostatic(dim=2, dx=0.1, kernel_gradient="standard").numerics.kernel_gradient == "standard"
    with pytest.raises(ValueError, match="variant is the old name of kernel_gradient"):
        Numerics(variant="standard", kernel_gradient="corrected")
    with pytest.raises(ValueError, match="not known|one of"):
        Numerics(variant="plain")
    sc = scenes.hydrostatic(dim=2, dx=0.1)
    d = sc.to_dict()
    d["numerics"] = {("variant" if k == "kernel_gradient" else k): v for k, v in d["numerics"].items()}
    d["numerics"]["variant"] = "standard"
    back = type(sc).from_dict(d)
    assert back.numerics == dataclasses.replace(sc.numerics, kernel_gradient="standard")
    assert Fluid is Material and sc.material == Material()
