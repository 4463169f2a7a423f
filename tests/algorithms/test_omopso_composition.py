"""OMOPSO by composition: its options are its settings' fields, each variant choice a component
chosen at setup, and a variant one entry of VARIANT_DEFAULTS."""

import dataclasses
import inspect

import pytest
from pymoo.optimize import minimize
from pymoo.problems import get_problem

from omopso_rl.algorithms.omopso import parameters as omopso_settings
from omopso_rl.algorithms.omopso.algorithm import OMOPSO, OMOPSOParameters
from omopso_rl.algorithms.omopso.archive import AutoEpsilon, FixedEpsilon
from omopso_rl.algorithms.omopso.member_evaluations import LocalSteps, NoRows, Reevaluation
from omopso_rl.algorithms.omopso.mutation import PolynomialMutation, ThirdsMutation
from omopso_rl.algorithms.omopso.velocity import (
    Constant,
    FallingInertia,
    MovingRange,
    Uniform,
    VelocityLimit,
    constricted,
    unconstricted,
    unlimited,
)
from omopso_rl.algorithms.options import option_schema
from omopso_rl.algorithms.registry import make_algorithm
from omopso_rl.core.errors import UserError


def test_the_keyword_options_are_the_settings_fields():
    fields = [f.name for f in dataclasses.fields(OMOPSOParameters)]
    assert fields[:2] == ["variant", "pop_size"]
    keywords = [
        p
        for p in inspect.signature(OMOPSO).parameters.values()
        if p.kind == p.KEYWORD_ONLY and p.name != "output"
    ]
    assert [p.name for p in keywords] == fields[2:]
    assert all(p.default is None for p in keywords)
    # what the registry checks a study's options against: the same names, typed as the fields
    schema = option_schema(OMOPSO.__init__, ("self", "pop_size", "output"))
    assert list(schema) == ["variant", *fields[2:]]
    assert schema["c1"] == omopso_settings.Coefficient | None
    for f in dataclasses.fields(OMOPSOParameters):
        assert f.metadata["help"], f"{f.name} has no help"


def test_an_option_is_converted_as_its_field_says():
    parameters = OMOPSO(c1=[2, 1.5 + 1.0], inertia=[1, 0], epsilon=[0.1, 0.2]).parameters
    assert parameters.c1 == (2.0, 2.5) and type(parameters.c1[0]) is float
    assert parameters.inertia == (1.0, 0.0)
    assert parameters.epsilon == (0.1, 0.2)
    assert OMOPSO(distribution_index=20).parameters.distribution_index == 20  # as given


def _components(variant, **options):
    algorithm = OMOPSO(pop_size=20, variant=variant, **options)
    algorithm.setup(get_problem("zdt1", n_var=6), termination=("n_gen", 3), seed=0)
    return algorithm


def test_each_variant_choice_is_a_component_chosen_at_setup():
    paper = _components("paper")
    assert paper.move.inertia == FallingInertia(0.5, 0.1)
    assert paper.move.c1 == Constant(1.5) and paper.move.c2 == Constant(1.5)
    assert paper.move.constrict is unconstricted and paper.move.limit is unlimited
    assert isinstance(paper.mutate, PolynomialMutation) and paper.mutate.share == 1.0
    assert isinstance(paper.local_steps, NoRows) and isinstance(paper.reevaluation, NoRows)
    assert paper.archive_update.epsilon == AutoEpsilon(0.0075)
    assert paper.archive_update.capacity == 100 and paper.leaders_update.capacity == 20

    classic = _components("classic")
    assert classic.move.inertia == Uniform(0.1, 0.5) and classic.move.c1 == Uniform(1.5, 2.0)
    assert isinstance(classic.mutate, ThirdsMutation)
    assert classic.archive_update.epsilon == FixedEpsilon(0.0075)
    assert classic.leaders_update.capacity == 100

    plus = _components("plus", reevaluation_share=0.1)
    assert plus.move.c1 == MovingRange((1.5, 2.5), 1.5, 1.0)
    assert plus.move.constrict is constricted and plus.move.limit.fraction == 0.5
    assert isinstance(plus.move.limit, VelocityLimit)
    assert plus.mutate.share == pytest.approx(1 / 6)
    assert isinstance(plus.local_steps, LocalSteps) and plus.local_steps.n == 4
    assert isinstance(plus.reevaluation, Reevaluation) and plus.reevaluation.n == 2


def test_a_variant_is_one_entry_of_the_defaults(monkeypatch):
    options = {"c1": (1.5, 2.5), "c2": (1.5, 2.5), "constriction": True, "velocity_limit": 0.5}
    monkeypatch.setitem(omopso_settings.VARIANT_DEFAULTS, "smpso-velocity", options)
    algorithm = make_algorithm("omopso", 12, 2, {"variant": "smpso-velocity"})
    assert algorithm.parameters.constriction and algorithm.parameters.velocity_limit == 0.5
    problem = get_problem("zdt1", n_var=6)
    own = minimize(problem, algorithm, ("n_gen", 8), seed=4)
    spelled_out = minimize(problem, OMOPSO(pop_size=12, **options), ("n_gen", 8), seed=4)
    assert own.F.tobytes() == spelled_out.F.tobytes()
    with pytest.raises(UserError, match="unknown OMOPSO variant 'smpso'; choose from: .*smpso-"):
        OMOPSO(variant="smpso")
