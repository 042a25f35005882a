"""The one rule for plain JSON values and the canonical text that configurations are hashed by."""
from __future__ import annotations

import json
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType

import numpy as np
import pytest

from sbaes.errors import SbaesValueError
from sbaes.io.canonical import canonical_json, config_hash, plain
from sbaes.io.files import json_text


@dataclass(frozen=True)
class Settings:
    cells: int = 8
    time_step: float | None = None
    sizes: tuple = (0.01, 0.02)


CONFIG = {"b": (1, 2.5, np.float64(0.1)),
          "a": {"z": np.arange(3), "p": Path("/x/y"), "u": "ü", "n": None, "t": True},
          "engine": Settings(), "up_to_extent": "inf", "f": 1e-17, "i": np.int64(7)}


def test_the_hash_of_a_configuration_is_what_stores_and_runs_already_record():
    # Computed by the store's own rule before it was merged into ``plain``: every hash
    # recorded in a manifest or run.json stays valid.
    assert canonical_json(CONFIG) == (
        '{"a":{"n":null,"p":"/x/y","t":true,"u":"ü","z":[0,1,2]},"b":[1,2.5,0.1],'
        '"engine":{"cells":8,"sizes":[0.01,0.02],"time_step":null},"f":1e-17,"i":7,'
        '"up_to_extent":"inf"}')
    assert config_hash(CONFIG) == "25daa8113ded292ea6eb0886d2bea5a8e02cfacc5e30ec7c6f4fee10ff9696c1"


def test_documents_and_hashes_see_the_same_values():
    assert plain(CONFIG) == json.loads(json_text(CONFIG))
    assert config_hash(CONFIG) == config_hash(plain(CONFIG))


def test_non_finite_numbers_become_null_and_inf_strings():
    assert plain({"nan": float("nan"), "up": float("inf"), "down": -np.inf}) == \
        {"nan": None, "up": "inf", "down": "-inf"}


def test_any_mapping_becomes_an_object():
    assert plain(MappingProxyType({"a": (1,)})) == {"a": [1]}


def test_a_value_json_cannot_hold_is_refused_by_name():
    with pytest.raises(SbaesValueError, match=r"JSON-like .* Got set at 'a\.b\[1\]'\."):
        config_hash({"a": {"b": [0, {1, 2}]}})


def test_where_an_operator_was_read_from_is_no_part_of_its_value(setups):
    operator = next(iter(setups.values())).operator
    assert operator.spans                       # read from a file: every literal located
    assert "spans" not in plain(operator)
    assert plain(operator) == plain(dataclasses.replace(operator, spans=()))
