"""Hypothesis drives the core, the allocation instance reader and the language server's message loop
with generated hostile input (a few seconds per target in CI; bench/fuzz.py runs them longer)."""

from __future__ import annotations

import random

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from . import targets

SETTINGS = settings(max_examples=60, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
SEEDS = targets.seed_texts()


@SETTINGS
@given(which=st.integers(0, len(SEEDS) - 1), seed=st.integers(0, 2**32), edits=st.integers(1, 25))
def test_core_on_mutated_files(which, seed, edits):
    targets.check_core(targets.mutate(SEEDS[which], random.Random(seed), edits))


@SETTINGS
@given(text=st.lists(st.sampled_from(targets.HOSTILE + list("abcxyz_019=")), max_size=60).map("".join))
def test_core_on_hostile_alphabet(text):
    targets.check_core(text)


@SETTINGS
@given(seed=st.integers(0, 2**32))
def test_instance_reader_on_mangled_json(seed):
    targets.check_instance(targets.instance_text(random.Random(seed)))


@SETTINGS
@given(text=st.text(max_size=200))
def test_instance_reader_on_any_text(text):
    targets.check_instance(text)


@SETTINGS
@given(data=st.binary(max_size=300) | st.builds(
    lambda n, body: f"Content-Length: {n}\r\n\r\n".encode() + body,
    st.integers(-5, 400) | st.sampled_from([10**20]), st.binary(max_size=100)))
def test_lsp_frames(data):
    targets.check_frames(data)


JSON = st.recursive(st.none() | st.booleans() | st.integers(-2**40, 2**40) | st.text(max_size=8),
                    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=12), inner, max_size=3),
                    max_leaves=8)
POSITION = st.fixed_dictionaries({"line": JSON | st.integers(-2, 2**32), "character": JSON | st.integers(-2, 2**32)})
PARAMS = st.fixed_dictionaries({"textDocument": st.just({"uri": "file:///x.tdl"}) | JSON, "position": POSITION | JSON},
                               optional={"query": JSON, "range": JSON, "context": JSON, "newName": JSON}) | JSON


@SETTINGS
@given(method=st.sampled_from(targets.METHODS), params=PARAMS, msg_id=st.integers(1, 10**6))
def test_lsp_requests_with_any_params_are_answered_once(method, params, msg_id):
    targets.check_request(method, params, msg_id)
