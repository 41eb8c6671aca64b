"""A model generated into the cache (rabbit-uniform, uniform links: codegen and a compile of
its own): where it is generated, and the model-generic dynamics checks of
tests/unit/test_dynamics.py run on it (`any_model`)."""

from __future__ import annotations

import json

import pytest
from conftest import GENERATED_DIR
from unit.test_dynamics import (  # noqa: F401 (collected here, on the uniform-link model)
    test_coriolis_matrix_consistent_with_bias_and_gravity,
    test_dDdt_minus_2C_is_skew_symmetric,
    test_energy_and_angular_momentum_match_numpy_reference,
    test_energy_conserved_without_input,
    test_forward_dynamics_satisfies_equations_of_motion,
    test_kinematics_follow_spec_formulas,
    test_mass_matrix_and_gravity_match_numpy_reference,
    test_mass_matrix_symmetric_positive_definite,
    test_swing_foot_position_and_velocity,
)


@pytest.fixture
def any_model(uniform_model):
    return uniform_model


def test_uniform_model_is_generated_into_the_cache(uniform_model, isolated_environment):
    gen = uniform_model.library.generated_dir
    assert isolated_environment in gen.parents
    assert json.loads((gen / "manifest.json").read_text())["model"]["name"] == "rabbit-uniform"
    assert json.loads((GENERATED_DIR / "manifest.json").read_text())["model"]["name"] == "rabbit"
