"""Cell-list neighbour table against brute force; overflow is reported, never silent."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxmps.core.config import StaticConfig
from jaxmps.core.state import Status
from jaxmps.numerics import neighbors

L0 = 0.02


def _cloud(n=600, seed=0):
    """Random jittered cloud of density ~1/l0^2 in a 0.5 x 0.5 m box, with some inactive slots."""
    rng = np.random.default_rng(seed)
    x = rng.random((n, 2)) * 0.5
    active = rng.random(n) > 0.1
    return jnp.asarray(x), jnp.asarray(active)


def _cfg(**kw):
    base = dict(l0=L0, capacity=600, domain_lo=(-0.05, -0.05), domain_hi=(0.55, 0.55),
                max_neighbors=64, cell_capacity=96)
    base.update(kw)
    return StaticConfig(**base)


def _sets(nbr, n):
    idx = np.asarray(nbr.idx)
    return [set(int(j) for j in row if j < n) for row in idx]


def test_cell_list_equals_brute_force():
    x, active = _cloud()
    cfg = _cfg()
    nbr, status = jax.jit(lambda x, a: neighbors.build(x, a, cfg, jnp.int32(0)))(x, active)
    assert int(status) == 0
    ref = neighbors.brute_force(x, active, cfg.cutoff)
    got = _sets(nbr, x.shape[0])
    assert got == ref
    np.testing.assert_array_equal(np.asarray(nbr.count), [len(s) for s in ref])
    # the pairs within the near cutoff fill each row's first near_count columns, so the first
    # near_width columns (near_view) hold every one of them
    near_ref = neighbors.brute_force(x, active, cfg.near_cutoff)
    idx, n_near = np.asarray(nbr.idx), np.asarray(nbr.near_count)
    assert [set(idx[i, :n_near[i]].tolist()) for i in range(len(ref))] == near_ref
    assert n_near.max() <= cfg.near_width < cfg.max_neighbors
    view = _sets(neighbors.near_view(nbr, cfg), x.shape[0])
    assert all(near <= v <= full for near, v, full in zip(near_ref, view, ref))
    # built with the slots' kinds, the table stores each neighbour's kind (-1 in padding)
    kind = jnp.asarray(np.arange(600) % 4, jnp.int8)
    with_kind, _ = neighbors.build(x, active, cfg, jnp.int32(0), kind)
    np.testing.assert_array_equal(np.asarray(with_kind.idx), idx)
    np.testing.assert_array_equal(np.asarray(with_kind.kind),
                                  np.where(idx < 600, np.arange(600)[np.minimum(idx, 599)] % 4, -1))


def test_near_view_needs_a_built_table_and_grows_with_the_full_one():
    """A table made by hand has no near-first order: near_view refuses it and names the fix.
    The near width is sized with max_neighbors, so the driver's regrowth grows both."""
    from jaxmps.core.state import NeighborList
    from jaxmps.core.validation import ConfigError

    x, _ = _cloud(20)
    cfg = _cfg(capacity=20)
    hand = NeighborList(idx=jnp.full((20, 64), 20, jnp.int32), ref_position=x,
                        count=jnp.zeros(20, jnp.int32))
    with pytest.raises(ConfigError, match="neighbors.build"):
        neighbors.near_view(hand, cfg)
    assert cfg.near_width < cfg.max_neighbors
    assert cfg.replace(max_neighbors=96).near_width > cfg.near_width
    assert _cfg(re_pnd=3.1, re_grad=3.1).near_cutoff is None  # one radius: one table


def test_drop_inactive_equals_a_build_without_them():
    """Deactivated particles leave the table in place: the same pair sets as a fresh build with
    the new mask, and the near part keeps every near pair, so idx < N marks the real pairs."""
    x, active = _cloud()
    cfg = _cfg()
    gone = active & (jnp.arange(600) % 7 == 0)
    kind = jnp.asarray(np.arange(600) % 4, jnp.int8)
    nbr, _ = neighbors.build(x, active, cfg, jnp.int32(0), kind)
    dropped = neighbors.drop_inactive(nbr, active & ~gone)
    fresh, _ = neighbors.build(x, active & ~gone, cfg, jnp.int32(0))
    assert _sets(dropped, 600) == _sets(fresh, 600)
    idx, kinds = np.asarray(dropped.idx), np.asarray(dropped.kind)
    assert np.all((kinds == -1) == (idx == 600))  # the dropped slots lose their kind too
    near_ref = neighbors.brute_force(x, active & ~gone, cfg.near_cutoff)
    assert all(near <= v for near, v in zip(near_ref, _sets(neighbors.near_view(dropped, cfg), 600)))


def test_neighbor_overflow_sets_bit_and_count_is_true():
    x, active = _cloud()
    cfg = _cfg(max_neighbors=8)
    nbr, status = neighbors.build(x, active, cfg, jnp.int32(0))
    assert int(status) & Status.NEIGHBOR_OVERFLOW
    ref = neighbors.brute_force(x, active, cfg.cutoff)
    # the count is the true number even though only 8 fit: the host can size the regrowth
    assert int(np.max(np.asarray(nbr.count))) == max(len(s) for s in ref) > 8


def test_cell_overflow_sets_bit():
    x, active = _cloud()
    nbr, status = neighbors.build(x, active, _cfg(cell_capacity=4), jnp.int32(0))
    assert int(status) & Status.CELL_OVERFLOW


def test_out_of_domain_sets_bit():
    x, active = _cloud()
    x = x.at[3].set(jnp.array([5.0, 5.0]))
    active = active.at[3].set(True)
    _, status = neighbors.build(x, active, _cfg(), jnp.int32(0))
    assert int(status) & Status.OUT_OF_DOMAIN


def _complete(nbr, x, active, radius):
    """Every active pair closer than ``radius`` at ``x`` is in the table (brute force)."""
    return all(want <= got for want, got in
               zip(neighbors.brute_force(x, active, radius), _sets(nbr, x.shape[0])))


def test_update_rebuilds_only_past_a_relative_skin():
    """Only relative motion stales the table: a translated cloud, or one particle moved by less
    than the skin, keeps it (and it is still complete at r_max); moved by more, it is rebuilt."""
    x, active = _cloud()
    cfg = _cfg()
    nbr, _ = neighbors.build(x, active, cfg, jnp.int32(0))
    shifted = x + jnp.array([3.0, -2.0]) * cfg.skin * cfg.l0
    assert not bool(neighbors.needs_rebuild(nbr, shifted, active, cfg))
    small = x.at[0, 0].add(0.9 * cfg.skin * cfg.l0)
    assert not bool(neighbors.needs_rebuild(nbr, small, active, cfg))
    assert _complete(nbr, small, active, cfg.r_max)
    big = x.at[0, 0].add(1.1 * cfg.skin * cfg.l0)
    assert bool(neighbors.needs_rebuild(nbr, big, active, cfg))
    nbr2, _ = neighbors.update(nbr, big, active, cfg, jnp.int32(0))
    assert _sets(nbr2, 600) == neighbors.brute_force(big, active, cfg.cutoff)


def test_kept_table_is_complete_under_random_relative_motion():
    """The criterion is a bound, never a guess. Smooth flows (translation plus a sine shear, up
    to several skins) and particle-wise noise (up to 1.2 skin each, so pairs can close by more
    than the skin): whenever it keeps the table, every pair within r_max is in it. It keeps
    some of both kinds and rebuilds others (a test that only kept or only rebuilt would prove
    nothing); with its threshold loosened 1.75x, the noise trials break this test (the bound is
    ~1.6x conservative for noise, exact for a rigid motion)."""
    x, active = _cloud(seed=3)
    cfg = _cfg()
    nbr, _ = neighbors.build(x, active, cfg, jnp.int32(0))
    rng = np.random.default_rng(7)
    skin = cfg.skin * cfg.l0
    kept, rebuilt = {"flow": 0, "noise": 0}, 0
    for trial in range(48):
        shift = rng.normal(size=2) * 0.05
        if trial % 2:
            k = rng.normal(size=2) * 2.0  # wavenumbers over the 0.5 m box, 1/m
            flow = np.stack([np.sin(k[0] * x[:, 1]), np.cos(k[1] * x[:, 0])], 1)
            d, kind = skin * rng.uniform(0.5, 8.0) * flow, "flow"
        else:
            ang = rng.uniform(0, 2 * np.pi, x.shape[0])
            mag = skin * rng.uniform(0.2, 1.2) * np.sqrt(rng.random(x.shape[0]))
            d, kind = mag[:, None] * np.stack([np.cos(ang), np.sin(ang)], 1), "noise"
        y = x + jnp.asarray(d + shift)
        if bool(neighbors.needs_rebuild(nbr, y, active, cfg)):
            rebuilt += 1
        else:
            kept[kind] += 1
            assert _complete(nbr, y, active, cfg.r_max), (trial, kind)
    assert min(kept.values()) >= 3 and rebuilt >= 5, (kept, rebuilt)


def test_vmapped_update_shares_the_rebuild_under_a_named_axis():
    """Two members, only the second moved past the skin. Unnamed, ``vmap`` turns the
    ``cond`` into a select (both branches run for both members); with ``batch_axis`` named, the
    decision is shared: a real ``cond`` that rebuilds both, each table complete for its member."""
    x, active = _cloud()
    cfg = _cfg()
    nbr, _ = neighbors.build(x, active, cfg, jnp.int32(0))
    xs = jnp.stack([x, x.at[0, 0].add(1.1 * cfg.skin * cfg.l0)])

    def run(c):
        return jax.vmap(lambda y: neighbors.update(nbr, y, active, c, jnp.int32(0)),
                        axis_name="ensemble")

    shared = _cfg(batch_axis="ensemble")
    prims = {str(e.primitive) for e in jax.make_jaxpr(run(shared))(xs).jaxpr.eqns}
    assert "cond" in prims
    assert "cond" not in {str(e.primitive) for e in jax.make_jaxpr(run(cfg))(xs).jaxpr.eqns}
    both, _ = jax.jit(run(shared))(xs)
    for k in range(2):
        np.testing.assert_array_equal(np.asarray(both.ref_position[k]), np.asarray(xs[k]))
        member = jax.tree_util.tree_map(lambda a: a[k], both)
        assert _sets(member, 600) == neighbors.brute_force(xs[k], active, cfg.cutoff)


@pytest.mark.parametrize("width", [1, 2, 7, 48, 145])
def test_row_count_and_pack_rows_match_numpy(width):
    """The blocked running count is exact for any row length (block padding included), and the
    packing keeps the kept entries in order and counts the rows that overflow."""
    rng = np.random.default_rng(width)
    keep = rng.random((37, width)) < 0.4
    vals = rng.integers(0, 1000, (37, width)).astype(np.int32)
    np.testing.assert_array_equal(np.asarray(neighbors.row_count(jnp.asarray(keep))),
                                  np.cumsum(keep, axis=1))
    out_w = max(1, width // 3)
    first = keep & (rng.random((37, width)) < 0.5)
    for mark in (None, first):
        packed, count, n_first = neighbors.pack_rows(
            jnp.asarray(keep), jnp.asarray(vals), out_w, -1,
            None if mark is None else jnp.asarray(mark))
        for i in range(37):
            kept = (vals[i][keep[i]] if mark is None else  # the marked ones first, both in order
                    np.concatenate([vals[i][mark[i]], vals[i][keep[i] & ~mark[i]]]))
            assert int(count[i]) == len(kept)
            assert int(n_first[i]) == (len(kept) if mark is None else int(mark[i].sum()))
            row = np.asarray(packed[i])
            np.testing.assert_array_equal(row[:min(len(kept), out_w)], kept[:out_w])
            assert np.all(row[len(kept):] == -1)


def test_rows_for_the_leading_slots_only():
    """With ``table_rows`` = R the table has rows for the first R slots, and every active
    particle, the trailing ones included, is still listed as a neighbour: the rows are the
    first R rows of the full table."""
    x, active = _cloud()
    cfg = _cfg()
    full, _ = neighbors.build(x, active, cfg, jnp.int32(0))
    part, _ = neighbors.build(x, active, cfg.replace(table_rows=450), jnp.int32(0))
    assert part.idx.shape == (450, cfg.max_neighbors) and part.count.shape == (450,)
    assert _sets(part, 600) == _sets(full, 600)[:450]
    assert any(j >= 450 for row in _sets(part, 600) for j in row)  # trailing slots are neighbours


def test_case_dummies_have_no_rows_and_step_as_with_rows():
    """A case stores its fixed dummies last and gives them no table row; the step is the same,
    to rounding, as with a row for every slot (the dummies' rows held only their own PND)."""
    import jaxmps
    from jaxmps import solver
    from jaxmps.cases.registry import build_neighbors, initial_state, table_rows
    from jaxmps.core.state import Kind
    from jaxmps.core.validation import ConfigError

    case = jaxmps.make_case("dam_break", dx=0.04)
    cfg, s = case.cfg, case.state
    kind = np.asarray(s.kind)
    assert cfg.rows == table_rows(kind) < cfg.capacity
    assert np.all(kind[cfg.rows:] == Kind.DUMMY) and kind[cfg.rows - 1] != Kind.DUMMY
    assert s.nbr.idx.shape[0] == cfg.rows and s.coarse.agg.shape == (cfg.rows,)
    every = cfg.replace(table_rows=None)
    s_every = s.replace(nbr=build_neighbors(s.position, s.active, every, s.kind)[0], coarse=None)
    out = []
    for c, st in ((cfg, s.replace(coarse=None)), (every, s_every)):
        chunk = solver.make_chunk(c, (), 40)
        out.append(chunk(st, case.params, 40)[0])
    a, b = out
    assert int(a.status) == 0 and int(b.status) == 0 and int(a.step) == 40
    assert float(jnp.max(jnp.abs(a.position - s.position))) > 0.1 * cfg.l0  # it moved
    np.testing.assert_allclose(np.asarray(a.position), np.asarray(b.position), rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.asarray(a.pressure), np.asarray(b.pressure), rtol=1e-7,
                               atol=1e-6 * float(jnp.max(b.pressure)))
    # a row count that leaves a wall without its row is refused
    with pytest.raises(ConfigError, match="table_rows"):
        initial_state(np.asarray(s.position), kind, cfg.replace(table_rows=cfg.rows - 1),
                      s.position.dtype)
