"""Validation of the model parameters (core.params): ranges, types, the mu_k <= mu_s rule."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from bistable_sim.core.params import PARAM_RANGES, Params, check_value, describe_range

FIELDS = [f.name for f in dataclasses.fields(Params)]


def test_every_field_has_a_range_and_the_defaults_are_the_papers():
    assert set(PARAM_RANGES) == set(FIELDS)
    p = Params()
    assert (p.zeta, p.alpha, p.n, p.V, p.mu_s, p.mu_k, p.d) == (0.01, 3.0, 1.0, 0.1, 0.6, 0.3, 20.0)
    assert p.as_dict() == {name: getattr(p, name) for name in FIELDS}
    assert list(p.as_dict()) == FIELDS


@pytest.mark.parametrize("name", FIELDS)
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_values_are_rejected_with_field_value_and_range(name, bad):
    with pytest.raises(ValueError) as info:
        Params(**{name: bad})
    assert str(info.value) == f"{name} must be finite and in {describe_range(name)}, got {bad!r}"


@pytest.mark.parametrize("name", FIELDS)
@pytest.mark.parametrize("bad", ["0.5", None, True, [1.0], 1 + 0j])
def test_wrong_types_are_rejected(name, bad):
    with pytest.raises(ValueError, match=rf"^{name} must be a finite number in "):
        Params(**{name: bad})


@pytest.mark.parametrize(
    ("name", "bad"),
    [
        ("alpha", 1.0),  # the issue: alpha <= 1 (no pre-compression) is not the mechanism
        ("alpha", 0.5),
        ("alpha", 100.5),
        ("d", 0.0),
        ("d", -20.0),
        ("zeta", -1e-12),
        ("n", -0.1),
        ("V", -0.1),
        ("V", 50.000001),
        ("mu_s", -0.6),
        ("mu_k", -0.3),
        ("omega", 0.0),
        ("h", 0.0),
    ],
)
def test_out_of_range_values_are_rejected(name, bad):
    with pytest.raises(ValueError) as info:
        Params(**{name: bad})
    assert str(info.value) == f"{name} must be finite and in {describe_range(name)}, got {bad!r}"


@pytest.mark.parametrize(
    ("name", "edge"),
    [("alpha", math.nextafter(1.0, 2.0)), ("alpha", 100.0), ("zeta", 0.0), ("n", 0.0), ("V", 0.0), ("d", 1e-9)],
)
def test_range_edges_that_are_allowed(name, edge):
    assert getattr(Params(**{name: edge}), name) == edge


def test_integers_beyond_the_float_range_are_a_value_error():
    with pytest.raises(ValueError, match=r"^n must be finite and in \[0, 1000\], got inf$"):
        Params(n=10**400)
    with pytest.raises(ValueError, match=r"^zeta must be finite and in \[0, 10\], got -inf$"):
        Params(zeta=-(10**400))


def test_the_ranges_are_read_only():
    with pytest.raises(TypeError):
        PARAM_RANGES["alpha"] = (0.0, 1.0, True, True)  # type: ignore[index]


def test_kinetic_friction_above_static_is_rejected():
    with pytest.raises(ValueError) as info:
        Params(mu_s=0.3, mu_k=0.6)
    assert str(info.value) == "mu_k must be in [0, mu_s] = [0, 0.3], got 0.6"
    assert Params(mu_s=0.4, mu_k=0.4).mu_k == 0.4  # no Stribeck drop: allowed


def test_values_are_stored_as_floats_and_numpy_scalars_are_accepted():
    p = Params(alpha=4, n=np.int64(2), V=np.float32(0.25), zeta=np.float64(0.02))
    assert (p.alpha, p.n, p.V, p.zeta) == (4.0, 2.0, 0.25, 0.02)
    assert all(type(getattr(p, name)) is float for name in FIELDS)


def test_frozen_and_replace_validates_again():
    p = Params()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.V = 0.5  # type: ignore[misc]
    q = p.replace(V=0.5)
    assert q.V == 0.5 and p.V == 0.1
    assert q == Params(V=0.5) and hash(q) == hash(Params(V=0.5))
    with pytest.raises(ValueError, match="V must be finite"):
        p.replace(V=math.nan)
    with pytest.raises(ValueError, match="mu_k must be in"):
        p.replace(mu_k=0.9)


def test_check_value_and_describe_range():
    assert check_value("n", 3) == 3.0
    assert describe_range("alpha") == "(1, 100]"
    assert describe_range("zeta") == "[0, 10]"
    with pytest.raises(ValueError, match=r"^zeta must be finite and in \[0, 10\], got -1.0$"):
        check_value("zeta", -1.0)
