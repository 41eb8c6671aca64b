"""Scenarios as TOML files: demand, knobs, controller settings, disturbance, the plant.

Built-in scenarios live in rabbit/scenarios/NAME.toml (paper-step, paper-sine,
paper-disturbance, docs/control.md); any other file can be given by path. Every key is
validated on load; errors name the file, the key and the problem.

The `[plant]` table (`Plant`) holds the simulated robot to physics: engine = "rigid" (or
"mujoco", rabbit.mujoco.plant), model = "" (the controller's model), torque_limit = 150 N m
(on by default; 0 = off), friction = 0.7 (mu) and contact = "slip" (the stance foot slides
under Coulomb friction when its reaction leaves the cone and sticks again; a fall "slip" past
max_slip = 0.02 m in one stance), "strict" (a friction-cone violation is a fall with cause
"slip") or "report" (counted). The older top-level
`torque_limit` key still works: it sets
plant.torque_limit (an error when [plant] gives a different one).
"""

from .checks import with_engine
from .files import load_scenario, resolve_scenario_path
from .notes import run_notes, run_warnings
from .tables import (
    ALPHA_MAX,
    KNOBS,
    PLANT_CONTACTS,
    PLANT_ENGINES,
    SCENARIOS_DIR,
    Critic,
    Demand,
    Disturbance,
    HighLevel,
    LowLevel,
    Plant,
    Scenario,
    ScenarioError,
)

__all__ = [
    "ALPHA_MAX",
    "KNOBS",
    "PLANT_CONTACTS",
    "PLANT_ENGINES",
    "SCENARIOS_DIR",
    "Critic",
    "Demand",
    "Disturbance",
    "HighLevel",
    "LowLevel",
    "Plant",
    "Scenario",
    "ScenarioError",
    "load_scenario",
    "resolve_scenario_path",
    "run_notes",
    "run_warnings",
    "with_engine",
]
