"""A lattice that has changed shape at constant area, as a fluid column does under a wave crest
(x / s, z s): the plain MPS divergence and number density read it as a change of volume, the
corrected divergence and the Wendland density (the quiet model's source) do not."""
import jax.numpy as jnp
import numpy as np
import pytest
from numerics_setup import lattice as make_lattice

from jaxmps.numerics import operators as ops

S = 1.25  # the stretch of a column under an H / h = 0.25 crest


def _squeezed(scale):
    m = 20
    cfg, pos, pairs, ij = make_lattice(m, 2, 0.02, 0.007, scale=scale, max_neighbors=64,
                                       cell_capacity=96)
    interior = np.all((ij >= 4) & (ij < m - 4), axis=1)  # every neighbour within 2.1 l0 exists
    return cfg, pos, pairs, ij, interior


@pytest.fixture(scope="module")
def squeezed():
    return _squeezed((1 / S, S))


def test_corrected_divergence_is_exact_where_the_plain_one_reads_a_dilation(squeezed):
    """u = A r: the corrected divergence is tr A at every particle, edges of the block included;
    the plain one weighs du/dx and dw/dz by C_xx and C_zz (1.36, 0.79 here), so a divergence-free
    field (tr A = 0) that squeezes x reads as a compression."""
    cfg, pos, pairs, _, interior = squeezed
    A = np.array([[-0.8, 0.3], [0.5, 0.8]])  # trace 0: no change of volume
    u = pos @ jnp.asarray(A).T + jnp.array([0.1, -0.2])
    w = ops.weight(pairs, cfg.re_grad * cfg.l0)
    C = ops.corrective_matrix(pairs, w, cfg.n0_grad, 2)
    div_c = np.asarray(ops.corrected_divergence(C, pairs, w, u, cfg.n0_grad, 1.0, 2))
    np.testing.assert_allclose(div_c, 0.0, atol=1e-10)
    plain = np.asarray(ops.divergence(pairs, w, u, cfg.n0_grad, 2))[interior]
    c = np.asarray(C)[interior]
    np.testing.assert_allclose(plain, -0.8 * c[:, 0, 0] + 0.8 * c[:, 1, 1], rtol=1e-10)
    assert np.all(plain < -0.4)  # -0.8 (1.36 - 0.79)
    half = np.asarray(ops.corrected_divergence(C, pairs, w, u, cfg.n0_grad, 0.5, 2))
    np.testing.assert_allclose(half, 0.5 * np.asarray(ops.divergence(pairs, w, u, cfg.n0_grad, 2)),
                               atol=1e-10)


def test_wendland_density_barely_reads_the_shape_change(squeezed):
    """Interior of the squeezed lattice (the same area per particle): the number density reads
    +7.5 % (a compression that is not there), the Wendland sum +1.8 %; both read 1 on the square
    lattice and a true 5 % dilation as -6.8 % / -8.9 %."""
    cfg, pos, pairs, _, interior = squeezed
    re = cfg.re_pnd * cfg.l0
    pnd = np.asarray(ops.number_density(ops.weight(pairs, re), cfg.capacity))[interior] / cfg.n0_pnd
    wen = np.asarray(ops.wendland_density(pairs, re))[interior] / cfg.n0_density
    np.testing.assert_allclose(pnd, 1.0753, atol=1e-3)
    np.testing.assert_allclose(wen, 1.0184, atol=1e-3)
    for scale, pnd_ref, wen_ref in (((1.0, 1.0), 1.0, 1.0),
                                    ((1.05**0.5, 1.05**0.5), 0.9317, 0.9114)):
        cfg, pos, pairs, _, interior = _squeezed(scale)
        n = np.asarray(ops.number_density(ops.weight(pairs, re), cfg.capacity))[interior]
        wd = np.asarray(ops.wendland_density(pairs, re))[interior]
        np.testing.assert_allclose(n / cfg.n0_pnd, pnd_ref, atol=1e-3)
        np.testing.assert_allclose(wd / cfg.n0_density, wen_ref, atol=1e-3)
