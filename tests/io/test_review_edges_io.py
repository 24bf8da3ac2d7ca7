"""The full-car loader's messages are as good as the half car's (third review)."""

from __future__ import annotations

import tomllib

import pytest

from aeroride.io.fullcar import example_full_car_path, full_car_from_dict
from aeroride.io.units import CarFileError


@pytest.fixture(scope="module")
def full_doc():
    return tomllib.loads(example_full_car_path().read_text(encoding="utf-8"))


def _edited(doc, table, old, new=None, value=None):
    d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in doc.items()}
    t = d[table]
    got = t.pop(old)
    t[new or old] = got if value is None else value
    return d


@pytest.mark.parametrize(
    ("table", "typo", "meant"),
    [("front", "anti_rol_bar", "anti_roll_bar"), ("chassis", "roll_inertai", "roll_inertia")],
)
def test_a_full_car_key_typo_gets_did_you_mean(full_doc, table, typo, meant):
    with pytest.raises(CarFileError) as err:
        full_car_from_dict(_edited(full_doc, table, meant, typo), "car.toml")
    assert str(err.value) == f"car.toml: {table}.{typo}: unknown key; did you mean '{meant}'?"


def test_an_unknown_key_lists_the_full_car_keys_too(full_doc):
    with pytest.raises(CarFileError) as err:
        full_car_from_dict(_edited(full_doc, "front", "unsprung_mass", "zzz"), "car.toml")
    msg = err.value.message
    assert msg.startswith("unknown key; expected one of: ")
    for key in ("unsprung_mass", "track_width", "anti_roll_bar", "roll_damper"):
        assert key in msg


def test_a_bad_full_car_value_says_what_it_got(full_doc):
    with pytest.raises(CarFileError) as err:
        full_car_from_dict(_edited(full_doc, "front", "anti_roll_bar", value="-60 N/mm"), "c")
    assert err.value.message == 'must be zero or positive, got "-60 N/mm"'


def test_a_half_car_file_is_named_as_one(tmp_path):
    from aeroride.io.carfile import read_car_document

    doc, _ = read_car_document(None)  # the built-in half car
    with pytest.raises(CarFileError) as err:
        full_car_from_dict(doc, "f3.toml")
    msg = str(err.value)
    assert "this is a half-car file" in msg
    assert all(k in msg for k in ("chassis.roll_inertia", "front.track_width", "rear.track_width"))
