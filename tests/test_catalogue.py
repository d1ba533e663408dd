"""The household catalogue: items with sources, seeded draws, ranges as the issue asks."""

import numpy as np
import pytest

from softgrasp.envs.model.catalogue import ObjectCatalogue
from softgrasp.envs.model.families import load_family

CATALOGUES = ("household_train", "household_unseen")
SEEDED_DRAWS = 20


@pytest.mark.parametrize("name", CATALOGUES)
def test_household_catalogue_draws_seeded_objects_in_its_ranges(name):
    cat = load_family(name)
    assert isinstance(cat, ObjectCatalogue) and len(cat.items) >= 5
    # One generator per sequence, many draws: the same seed gives the same sequence, another
    # seed another one, and the draws within a sequence differ.
    a, b, c = ([cat.sample(rng) for _ in range(SEEDED_DRAWS)]
               for rng in (np.random.default_rng(3), np.random.default_rng(3),
                           np.random.default_rng(4)))
    assert a == b and a != c
    assert len({s.content_hash() for s in a}) == SEEDED_DRAWS
    rng = np.random.default_rng(0)
    specs = [cat.sample(rng) for _ in range(300)]
    mass = np.array([s.mass_kg for s in specs])
    mu = np.array([s.friction for s in specs])
    assert 0.005 <= mass.min() and mass.max() <= 0.6
    assert 0.3 <= mu.min() and mu.max() <= 1.0 and mu.std() > 0.1
    assert min(s.strain_limit for s in specs) <= 0.08  # fragile items are drawn


def test_household_catalogues_share_no_item():
    train, unseen = (set(load_family(n).item_names()) for n in CATALOGUES)
    assert not train & unseen


def test_every_item_cites_a_named_source():
    for name in CATALOGUES:
        cat = load_family(name)
        assert all(item.sources for item in cat.items)
        assert all(s in cat.sources for item in cat.items for s in item.sources)


def _base(**item):
    return {"name": "c", "nominal_friction": 0.6, "sources": {"a": "a book"},
            "items": [{"name": "thing", "sources": ["a"], "shapes": ["box"],
                       "size_m": 0.05, "mass_kg": 0.1, "spring_stiffness_n_per_m": 500.0,
                       **item}]}


@pytest.mark.parametrize("item, message", [
    ({"sources": ["b"]}, "cites \\['b'\\]"),
    ({"sources": []}, "sources must list"),
    ({"weight": -1.0}, "weight"),
    ({"shapes": ["blob"]}, "thing.*blob"),
])
def test_a_bad_item_fails_naming_it(item, message):
    with pytest.raises(ValueError, match=message):
        ObjectCatalogue.from_dict(_base(**item))
