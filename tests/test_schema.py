"""One settings schema: a law's gains and the configuration's sections are described by
the same :class:`posectl.schema.Setting`, checked by one :meth:`Setting.problem`."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
import pytest

from posectl.config import section_settings, setting_of
from posectl.control.common import gain, validate_gains
from posectl.control.polar import PolarGains
from posectl.errors import ConfigError
from posectl.schema import Setting


def test_a_gain_is_a_setting_and_the_configuration_reads_it_as_it_is() -> None:
    declared = {f.name: f.metadata["setting"] for f in fields(PolarGains)}
    read = {name: setting for name, setting, _ in section_settings("control.polar")}
    assert read == declared
    assert all(isinstance(s, Setting) for s in read.values())
    assert setting_of("control.polar", "k_rho") is declared["k_rho"]


@pytest.mark.parametrize(
    ("setting", "value", "why"),
    [
        (Setting("float", "m", "", minimum=0.0, exclusive=True), 0.0, "out of range"),
        (Setting("float", "m", ""), float("nan"), "not a finite number"),
        (Setting("float", "m", ""), "1", "not a number"),
        (Setting("float", "m", ""), True, "not a number"),
        (Setting("int", "", ""), 1.5, "not an integer"),
        (Setting("bool", "", ""), 1, "not true or false"),
        (Setting("choice", "", "", choices=("a", "b")), "c", "unknown"),
        (Setting("str", "", ""), 3, "not a string"),
        (Setting("float", "m", "", maximum=2.0), 2.0, None),
        (Setting("int", "", "", minimum=1), 3.0, None),
    ],
)
def test_problem_names_why_a_value_is_refused(setting: Setting, value: object, why: str) -> None:
    assert setting.problem(value) == why


def test_the_same_bounds_refuse_a_gain_in_the_library_and_in_the_configuration() -> None:
    @dataclass(frozen=True)
    class Gains:
        k_v: float = gain(0.5, "1/s", "speed per metre", minimum=0.0, exclusive=True)

        def __post_init__(self) -> None:
            validate_gains(self)

    with pytest.raises(
        ValueError, match=r"^k_v = -1 1/s: out of range; expected a finite number > 0$"
    ):
        Gains(k_v=-1)
    with pytest.raises(ValueError, match=r"^k_v = nan 1/s: not a finite number; expected"):
        Gains(k_v=np.array([0.5, np.nan]))  # type: ignore[arg-type]
    schema = fields(Gains)[0].metadata["setting"]
    with pytest.raises(ConfigError, match=r"^\[control.x\] k_v = -1: out of range; expected a "):
        schema.check(-1, "[control.x] k_v")
    assert schema.check(2, "[control.x] k_v") == 2.0
