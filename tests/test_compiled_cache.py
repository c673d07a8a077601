"""The compiled form of a model is cached per model object and does not keep the model alive (issue 22: a design
sweep makes thousands of models in one process)."""

from __future__ import annotations

import dataclasses
import gc
import importlib

import numpy as np

import origami_haptics as oh
C = importlib.import_module("origami_haptics.mechanism.compiled")  # the package's `compiled` is the function


def _variant(k: int) -> oh.DeviceModel:
    m = oh.default_model()
    return dataclasses.replace(m, geometry=dataclasses.replace(m.geometry, rod_length=m.geometry.rod_length + 1e-5 * k))


def test_a_model_no_one_holds_leaves_the_cache():
    models = [_variant(k) for k in range(1, 6)]
    forms = [C.compiled(m) for m in models]
    keys = {id(m) for m in models}
    assert keys <= set(C._CACHE)
    assert all(c.model is m for c, m in zip(forms, models))
    C.compiled(oh.default_model())  # the last one used is another model: _LAST holds none of these
    del models
    gc.collect()
    assert not keys & set(C._CACHE)
    assert all(c.model is None for c in forms)  # the compiled forms held them weakly


def test_the_cached_form_is_the_models_own_while_it_lives():
    m = _variant(7)
    c = C.compiled(m)
    assert C.compiled(m) is c
    other = _variant(8)
    assert C.compiled(other) is not c and C.compiled(m) is c
    # a model made again from the same numbers is another object with its own (equal) form
    again = _variant(7)
    c2 = C.compiled(again)
    assert c2 is not c and np.array_equal(c2.geometry, c.geometry) and c2.assembly_sign == c.assembly_sign
