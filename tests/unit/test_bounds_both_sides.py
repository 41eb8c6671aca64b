"""The bounds checked twice: by the scenario loader (rabbit.scenario, whose errors name the
file and the TOML key; HybridOptions where it has the field) and by the C core
(rabbit_wi_check_config at rabbit_walk_init, rabbit_walk_scenario_check).

SAME: the two sides check the same range; both refuse the values just outside and both
accept its edges. NESTED: the scenario's sane range (rabbit.scenario.ranges) lies inside the
C core's hard limit; both accept the scenario's edges and both refuse the values just
outside the C limit. ENUMS: each name the loader accepts maps to a code the C core accepts,
and the codes next to them are refused. The number of demand changes: the C driver's limit
on both sides.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import pytest
from conftest import requires_gcc

from rabbit import walk_config
from rabbit.gait import load_gait
from rabbit.scenario import ScenarioError, load_scenario
from rabbit.scenario.ranges import DEMAND_CHANGES_MAX
from rabbit.sim.options import HybridOptions
from rabbit.walk import (
    DEMAND_SINE,
    DEMAND_STEPS,
    FEEDBACK_MEASURED,
    FEEDBACK_MODEL,
    Core,
    ScenarioDriver,
    Walker,
    WalkError,
)

pytestmark = requires_gcc

BELOW_ZERO = -math.ulp(0.0)
TINY = math.ulp(0.0)


@dataclass(frozen=True)
class Bound:
    """A TOML key, its C field, values both sides refuse and values both accept; `toml` and
    `c` are the other values the check reads (the same on both sides)."""

    key: str
    c_field: str
    refused: tuple
    accepted: tuple
    option: str | None = None  # HybridOptions' field of the same check
    toml: dict = field(default_factory=dict)
    c: dict = field(default_factory=dict)
    driver: bool = False  # a rabbit_walk_scenario field

    def __str__(self) -> str:
        return self.key


SAME = [
    Bound(
        "low_level.friction_margin",
        "friction_margin",
        (0.0, -0.5, math.nextafter(1.0, 2.0)),
        (TINY, 1.0),
        option="friction_margin",
    ),
    Bound(
        "low_level.normal_force_min",
        "filter_normal_min",
        (BELOW_ZERO, math.inf),
        (0.0, 1e300),
        option="filter_normal_min",
    ),
    Bound(
        "low_level.observer_gain",
        "observer_gain",
        (BELOW_ZERO, math.nextafter(500.0, math.inf)),
        (0.0, 500.0),
        option="observer_gain",
        toml={"dt": 2e-3},
        c={"dt": 2e-3},
    ),
    Bound("low_level.substeps", "substeps", (0, 17), (1, 16), option="substeps"),
]

NESTED = [
    Bound(
        "low_level.dt",
        "dt",
        (math.nextafter(1e-6, 0.0), math.nextafter(0.1, 1.0), 0.0),
        (1e-5, 1e-2),
        toml={"observer_gain": 0.0},
        c={"observer_gain": 0.0},
    ),
    Bound("high_level.update_period", "update_period", (0.0, -1e-3), (1e-4, 1.0)),
    Bound("plant.max_slip", "max_slip", (0.0, math.inf), (1e-6, 10.0), option="max_slip"),
    Bound(
        "demand.period",
        "demand_period",
        (0.0, -1.0),
        (1.0, 1e6),
        toml={"kind": "sine"},
        c={"demand_kind": DEMAND_SINE},
        driver=True,
    ),
]

ENUMS = {
    "plant.contact": ("contact", walk_config.CONTACT_CODES, False),
    "high_level.feedback": (
        "feedback",
        {"model": FEEDBACK_MODEL, "measured": FEEDBACK_MEASURED},
        False,
    ),
    "demand.kind": ("demand_kind", {"steps": DEMAND_STEPS, "sine": DEMAND_SINE}, True),
}


@pytest.fixture(scope="module")
def paper():
    return load_gait("paper")


def _toml(v) -> str:
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return repr(v)


def _scenario(tmp_path, key: str, value, others: dict):
    table, name = key.split(".")
    lines = [f"{name} = {_toml(value)}", *(f"{k} = {_toml(v)}" for k, v in others.items())]
    path = tmp_path / "bound.toml"
    path.write_text('name = "bound"\n\n' + f"[{table}]\n" + "\n".join(lines) + "\n")
    return load_scenario(path)


def _c_check(gait, c_field: str, value, others: dict, driver: bool) -> None:
    """WalkError when the C core refuses c_field = value (the rest: its defaults)."""
    core = Core.of(gait.library)
    if driver:
        drv = ScenarioDriver(core)
        for k, v in {**others, c_field: value}.items():
            drv[k] = v
        drv.check()
        return
    cfg = walk_config.external(core, gait.M, HybridOptions(), gait.beta, None)
    for k, v in {**others, c_field: value}.items():
        cfg[k] = v
    Walker(gait.library, cfg)


def _python_refuses(tmp_path, b: Bound, value) -> None:
    with pytest.raises(ScenarioError, match=f"key '{b.key}'"):
        _scenario(tmp_path, b.key, value, b.toml)
    if b.option is not None:
        with pytest.raises(ValueError, match=f"HybridOptions.{b.option}"):
            HybridOptions(**{b.option: value, **b.c})


def _python_accepts(tmp_path, b: Bound, value) -> None:
    sc = _scenario(tmp_path, b.key, value, b.toml)
    table, name = b.key.split(".")
    assert getattr(getattr(sc, table), name) == value
    if b.option is not None:
        assert getattr(HybridOptions(**{b.option: value, **b.c}), b.option) == value


@pytest.mark.parametrize("b", SAME + NESTED, ids=str)
def test_both_sides_refuse_outside_and_accept_the_edges(tmp_path, paper, b):
    for value in b.refused:
        _python_refuses(tmp_path, b, value)
        with pytest.raises(WalkError, match=rf"{b.c_field} must"):
            _c_check(paper, b.c_field, value, b.c, b.driver)
    for value in b.accepted:
        _python_accepts(tmp_path, b, value)
        _c_check(paper, b.c_field, value, b.c, b.driver)


@pytest.mark.parametrize("key", sorted(ENUMS))
def test_every_name_the_loader_takes_is_a_code_the_c_core_takes(tmp_path, paper, key):
    c_field, codes, driver = ENUMS[key]
    for name, code in codes.items():
        _scenario(tmp_path, key, name, {})
        _c_check(paper, c_field, code, {}, driver)
    with pytest.raises(ScenarioError, match=f"key '{key}'"):
        _scenario(tmp_path, key, "other", {})
    for code in (min(codes.values()) - 1, max(codes.values()) + 1):
        with pytest.raises(WalkError, match=rf"{c_field} must"):
            _c_check(paper, c_field, code, {}, driver)


def test_both_sides_take_at_most_the_c_drivers_number_of_demand_changes(tmp_path, paper):
    drv = ScenarioDriver(Core.of(paper.library))
    assert drv.layout.fields["demand_changes"].length == 2 * DEMAND_CHANGES_MAX
    for n in (DEMAND_CHANGES_MAX, DEMAND_CHANGES_MAX + 1):
        changes = "[" + ", ".join(f"[{i + 1}, 1.0]" for i in range(n)) + "]"
        path = tmp_path / "changes.toml"
        path.write_text(f'name = "changes"\n\n[demand]\nchanges = {changes}\n')
        drv["demand_n_changes"] = n
        if n <= DEMAND_CHANGES_MAX:
            load_scenario(path)
            drv.check()
        else:
            with pytest.raises(ScenarioError, match="key 'demand.changes'"):
                load_scenario(path)
            with pytest.raises(WalkError, match="demand_n_changes must"):
                drv.check()


@pytest.mark.parametrize("c_field", ["max_flight", "max_lift"])
def test_the_c_core_refuses_a_bad_hop_bound(paper, c_field):
    """The rigid plant's hop bounds are C only (tied to MuJoCo's in test_core_contract):
    negative or non-finite refused, 0 (any flight a fall) taken."""
    for value in (-1e-3, math.inf, math.nan):
        with pytest.raises(WalkError, match=rf"{c_field} must"):
            _c_check(paper, c_field, value, {}, False)
    _c_check(paper, c_field, 0.0, {}, False)
