"""Determination table: lookup, asymmetry, extension from files."""

from __future__ import annotations

import json

import pytest

from monitor.determination import CauseTable, determine, load_cause_table


def test_default_table_names_parts_and_causes():
    table = CauseTable.default()
    coulomb = determine(table, "coulomb", "up")
    assert "bearing" in coulomb.part and any("brake" in c for c in coulomb.causes)
    assert any("lubrica" in c for c in coulomb.causes)
    assert "lubricant" in determine(table, "viscous", "up").part
    periodic = determine(table, "periodic", "up")
    assert any("eccentricity" in c for c in periodic.causes)
    assert any("misalignment" in c for c in periodic.causes)
    assert "payload" in determine(table, "inertia", "up").part
    assert determine(table, "coulomb", "down").causes  # decreases are covered too


def test_asymmetric_change_adds_direction_dependent_causes():
    table = CauseTable.default()
    plain = determine(table, "coulomb_neg", "up")
    asym = determine(table, "coulomb_neg", "up", asymmetric=True)
    assert asym.causes[: len(plain.causes)] == plain.causes
    assert any("one direction" in c for c in asym.causes)
    assert asym.part.endswith("direction dependent")


def test_extension_from_toml_and_json(tmp_path):
    toml = tmp_path / "causes.toml"
    toml.write_text('[viscous.up]\npart = "gearbox oil"\ncauses = ["oil too cold"]\n'
                    '[stiction.up]\npart = "seal"\ncauses = []\n')
    table = load_cause_table(toml)
    assert determine(table, "viscous", "up").part == "gearbox oil"
    assert determine(table, "stiction", "up").part == "seal"
    assert determine(table, "coulomb", "up") == determine(CauseTable.default(), "coulomb", "up")
    path = tmp_path / "causes.json"
    path.write_text(json.dumps(table.to_dict()))
    assert load_cause_table(path, base=CauseTable.from_dict({})).to_dict() == table.to_dict()


def test_unknown_parameter_is_reported_not_raised():
    assert "no entry" in determine(CauseTable.default(), "backlash", "up").part


@pytest.mark.parametrize(
    ("content", "match"),
    [('[coulomb.sideways]\npart = "x"\n', "change"),
     ('[coulomb.up]\ncauses = ["x"]\n', "part"),
     ('[coulomb.up]\npart = "x"\ncauses = "x"\n', "causes"),
     ("[coulomb.up\n", "does not parse")],
)
def test_bad_tables_are_refused(tmp_path, content, match):
    path = tmp_path / "bad.toml"
    path.write_text(content)
    with pytest.raises(ValueError, match=match):
        load_cause_table(path)


def test_change_must_be_up_or_down():
    with pytest.raises(ValueError, match="change"):
        determine(CauseTable.default(), "coulomb", "sideways")
