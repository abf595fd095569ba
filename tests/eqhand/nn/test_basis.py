"""Equivariant bases: dimension equals emlp's, exact float64 solutions, the same with and without
jax x64, disk cache round trip, and corrupted or tampered cache files detected and re-solved."""

from __future__ import annotations

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from emlp.groups import SO
from emlp.reps import Scalar, V

from eqhand.nn import BasisCacheWarning, basis_cache_dir, hom_basis
from eqhand.nn import basis as basis_mod

from ._support import GROUPS, rotations

PAIRS = [(a, b) for a in range(3) for b in range(3)]


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch):
    """An empty disk cache and an empty in-process memo (restored afterwards)."""
    monkeypatch.setenv("EQHAND_CACHE", str(tmp_path))
    saved = dict(basis_mod._MEMORY)
    basis_mod.clear_memory_cache()
    yield tmp_path / "emlp-bases"
    basis_mod._MEMORY.clear()
    basis_mod._MEMORY.update(saved)


@pytest.mark.parametrize("name", ["SO(2)", "SO(3)"])
def test_dimension_matches_emlp_and_constraint_holds_in_float64(name):
    G = GROUPS[name]
    d = G.d
    for a, b in PAIRS:
        basis = hom_basis(G, a, b)
        rep = (Scalar(G) if a == 0 else (V**a)(G)) >> (Scalar(G) if b == 0 else (V**b)(G))
        assert basis.shape == (rep.equivariant_basis().shape[-1], d**b, d**a)
        flat = basis.reshape(basis.shape[0], d ** (a + b))
        assert np.abs(flat @ flat.T - np.eye(len(flat))).max(initial=0.0) < 1e-12
        # a random float64 rotation: rho_b(g) B rho_a(g)^T == B, to float64 precision
        g = rotations(name, 1, seed=a * 3 + b)[0].numpy()
        ra, rb = (np.ones((1, 1)), np.ones((1, 1)))
        for _ in range(a):
            ra = np.kron(ra, g)
        for _ in range(b):
            rb = np.kron(rb, g)
        assert np.abs(rb @ basis @ ra.T - basis).max(initial=0.0) < 1e-12


def test_known_bases():
    assert hom_basis(SO(3), 1, 1).shape[0] == 1  # the identity
    np.testing.assert_allclose(hom_basis(SO(3), 1, 1)[0], np.eye(3) / np.sqrt(3), atol=1e-14)
    so2 = hom_basis(SO(2), 1, 1)  # identity and the 90-degree rotation
    assert so2.shape[0] == 2
    span = so2.reshape(2, 4).T
    for target in (np.eye(2), np.array([[0.0, -1.0], [1.0, 0.0]])):
        coef, res, *_ = np.linalg.lstsq(span, target.reshape(4), rcond=None)
        assert np.abs(span @ coef - target.reshape(4)).max() < 1e-14
    assert hom_basis(SO(3), 1, 0).shape[0] == 0 and hom_basis(SO(2), 0, 1).shape[0] == 0


def test_same_basis_with_and_without_jax_x64(fresh_cache):
    """escnn switches jax x64 on; the solver must not care. Solve again, from scratch, with the
    opposite x64 setting and compare bit for bit."""
    pairs = [("SO(2)", 1, 1), ("SO(3)", 1, 2), ("SO(3)", 2, 2)]
    ours = {p: hom_basis(GROUPS[p[0]], p[1], p[2]).copy() for p in pairs}
    before = bool(jax.config.jax_enable_x64)
    basis_mod.clear_memory_cache()
    for f in fresh_cache.glob("*.npz"):
        f.unlink()
    jax.config.update("jax_enable_x64", not before)
    try:
        assert jnp.ones(1).dtype == (jnp.float32 if before else jnp.float64)
        theirs = {p: hom_basis(GROUPS[p[0]], p[1], p[2]).copy() for p in pairs}
    finally:
        jax.config.update("jax_enable_x64", before)
    for p in pairs:
        # exact by construction: the solver is numpy float64 whatever jax's x64 switch: the same computation twice
        np.testing.assert_array_equal(theirs[p], ours[p])


def test_cache_round_trip(fresh_cache):
    first = hom_basis(SO(3), 2, 2)
    files = sorted(fresh_cache.glob("*.npz"))
    assert len(files) == 1 and basis_cache_dir() == fresh_cache
    assert not list(fresh_cache.glob("*.tmp"))  # written atomically, no leftovers
    with np.load(files[0], allow_pickle=False) as data:
        key = json.loads(str(data["key"]))
        assert key["group"] == "SO(3)" and key["rep_in"] == "V**2" and key["rep_out"] == "V**2"
    basis_mod.clear_memory_cache()
    calls = []
    real_solve = basis_mod._solve
    basis_mod._solve = lambda *a: calls.append(a) or real_solve(*a)
    try:
        again = hom_basis(SO(3), 2, 2)
    finally:
        basis_mod._solve = real_solve
    assert calls == []  # read from disk, not solved
    np.testing.assert_array_equal(first, again)  # exact by construction: a stored copy read back
    assert not again.flags.writeable


@pytest.mark.parametrize("damage", ["garbage", "truncated", "tampered", "wrong_key"])
def test_corrupted_cache_file_is_detected_and_resolved(fresh_cache, damage):
    good = hom_basis(SO(2), 1, 1).copy()
    (path,) = fresh_cache.glob("*.npz")
    if damage == "garbage":
        path.write_bytes(b"not a zip file at all")
    elif damage == "truncated":
        path.write_bytes(path.read_bytes()[:40])
    else:
        with np.load(path) as data:
            basis, key = np.array(data["basis"]), str(data["key"])
        if damage == "tampered":  # still orthonormal, but no longer equivariant
            basis = np.stack([basis[0], np.array([[1.0, 0.0], [0.0, -1.0]]) / np.sqrt(2)])
        else:
            key = key.replace("V**1", "V**7")
        with open(path, "wb") as fh:
            np.savez(fh, basis=basis, key=np.array(key))
    basis_mod.clear_memory_cache()
    with pytest.warns(BasisCacheWarning, match="could not be used"):
        again = hom_basis(SO(2), 1, 1)
    # exact by construction: the re-solved basis is the same computation as the first
    np.testing.assert_array_equal(again, good)
    basis_mod.clear_memory_cache()
    np.testing.assert_array_equal(hom_basis(SO(2), 1, 1), good)  # the file was rewritten: no warning now


def test_bad_ranks_raise():
    with pytest.raises(ValueError, match="non-negative int rank_in"):
        hom_basis(SO(3), -1, 1)
