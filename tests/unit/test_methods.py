"""The method registries (taisph.methods): every choice a named, cited entry; Numerics takes its allowed names from
them; the README's departures table is the one the registries generate."""
import pathlib
import re
import subprocess
import sys
from dataclasses import asdict, fields

import pytest

from taisph import methods
from taisph.scene import CHOICES, VARIANTS, Numerics, departures_table

README = pathlib.Path(__file__).resolve().parents[2] / "README.md"


def test_every_registry_is_a_numerics_field_whose_default_is_an_entry():
    names = {f.name for f in fields(Numerics)}
    plain = Numerics()
    for r in methods.REGISTRIES:
        assert r.field in names, r.field
        assert getattr(plain, r.field) in r.names(), r.field
        assert len(set(r.names())) == len(r.names()), r.field
        for m in r.entries:
            assert m.summary and m.cites, (r.field, m.name)
    for r in methods.RULES:
        assert r.field in names and r.summary and r.cites, r.field
    assert set(VARIANTS) == set(methods.REGISTRY["kernel_gradient"].names())
    assert CHOICES == {r.field: r.names() for r in methods.REGISTRIES}


def test_every_preconditioner_entry_is_one_the_solver_can_make():
    from taisph.multilevel import PRECONDITIONERS, make_preconditioner
    assert set(PRECONDITIONERS) == set(methods.REGISTRY["cg_preconditioner"].names())
    with pytest.raises(ValueError, match="jacobi, multilevel"):
        make_preconditioner("ilu", None, None)


def test_every_string_choice_of_numerics_has_a_registry():
    """A new string option added to Numerics without a registry entry fails here."""
    registered = set(methods.REGISTRY)
    free_text = {"preset"}
    for f in fields(Numerics):
        if isinstance(getattr(Numerics(), f.name), str) and f.name not in free_text:
            assert f.name in registered, f"Numerics.{f.name} is a method choice with no registry in taisph.methods"


@pytest.mark.parametrize("field", [r.field for r in methods.REGISTRIES])
def test_a_name_outside_a_registry_is_refused_with_the_registry_names(field):
    with pytest.raises(ValueError) as e:
        Numerics(**{field: "no_such_method"})
    for name in methods.REGISTRY[field].names():
        assert name in str(e.value)


def test_departures_are_exactly_the_fields_where_the_default_and_the_paper_differ():
    d, p = asdict(Numerics()), asdict(Numerics.from_preset("zheng2014"))
    rows = methods.departures(d, p)
    listed = [row[0] for row in rows]
    expect = [r.title for r in (*methods.REGISTRIES, *methods.RULES) if d[r.field] != p[r.field]]
    assert listed == expect and listed   # the default does depart from the paper
    assert "PPE source" in listed         # the projection against Eq. 11


def test_the_readme_departures_table_is_the_generated_one():
    text = README.read_text()
    m = re.search(r"<!-- departures: python -m taisph methods --departures -->\n(.*?)\n<!-- end departures -->",
                  text, re.S)
    assert m, "README.md has lost its generated departures table"
    assert m.group(1) == departures_table(), "README.md's departures table is stale: paste " \
                                             "`python -m taisph methods --departures` between its markers"


def test_the_methods_command_lists_every_entry():
    out = subprocess.run([sys.executable, "-m", "taisph", "methods"], capture_output=True, text=True, check=True,
                         timeout=120).stdout
    for r in methods.REGISTRIES:
        assert f"Numerics.{r.field}" in out
        for m in r.entries:
            assert f"  {m.name}: " in out and m.cites in out
    for r in methods.RULES:
        assert f"  {r.field} (" in out
