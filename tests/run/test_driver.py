"""Host driver: one compilation per run, capacity growth instead of dropped pairs, failures
reported with the step; rollout is pure and agrees with simulate, under jit, vmap and grad."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxmps
from jaxmps import solver
from jaxmps.core.state import Status


@pytest.fixture(scope="module")
def small():
    """A tiny dam break (dx = 0.04): 200 fluid particles."""
    return jaxmps.make_case("dam_break", dx=0.04)


def test_one_compilation_per_run(small):
    solver.make_chunk.cache_clear()
    run = jaxmps.simulate(small, t_end=0.06, every=10)
    chunk = solver.make_chunk(small.cfg, small.probes, 10)
    assert chunk._cache_size() == 1
    assert run.summary["steps"] == 60
    # a second run with other coefficient values reuses the compilation
    jaxmps.simulate(small, t_end=0.03, every=10, params=small.params.replace(nu=2e-6))
    assert chunk._cache_size() == 1


def test_overflow_grows_capacity_and_matches_a_big_table(small):
    """The initial layout has at most 36 neighbours; compression in the run raises that to 39.
    A table of width 37 overflows mid-run: the driver grows it, redoes the chunk, and the result
    equals the run that had room from the start."""
    tight = jaxmps.make_case("dam_break", dx=0.04, max_neighbors=37)
    assert tight.cfg.max_neighbors == 37
    run_t = jaxmps.simulate(tight, t_end=0.15, every=10)
    run_b = jaxmps.simulate(small, t_end=0.15, every=10)
    assert run_t.summary["capacity_growths"] >= 1 and run_t.summary["max_neighbors"] > 37
    assert run_b.diagnostics["max_neighbors"].max() > 37  # the overflow was real
    np.testing.assert_allclose(np.asarray(run_t.state.position), np.asarray(run_b.state.position),
                               rtol=0, atol=1e-8)  # round-off of sums of another width


def test_initial_capacities_grow_to_fit_the_layout():
    case = jaxmps.make_case("dam_break", dx=0.04, max_neighbors=8, cell_capacity=8)
    assert case.cfg.max_neighbors >= 36 and case.cfg.cell_capacity > 8
    assert int(jnp.max(case.state.nbr.count)) <= case.cfg.max_neighbors


def test_growth_limit_is_an_error_not_silence(small):
    tight = jaxmps.make_case("dam_break", dx=0.04, max_neighbors=37)
    with pytest.raises(jaxmps.SimulationError, match="neighbour overflow"):
        jaxmps.simulate(tight, t_end=0.15, every=10, max_growth=0)


def test_cg_failure_stops_the_run_with_step_and_cause(small, tmp_path):
    bad = jaxmps.make_case("dam_break", dx=0.04, cg_maxiter=2)
    out = tmp_path / "fail.h5"
    with pytest.raises(jaxmps.SimulationError) as err:
        jaxmps.simulate(bad, t_end=0.05, every=10, out=str(out))
    e = err.value
    assert e.bits & Status.CG_NOT_CONVERGED and e.step == 1
    assert "pressure Poisson solve did not converge" in str(e) and "cg_maxiter" in str(e)
    run = jaxmps.io.load(str(out))  # the output up to the last good frame is readable
    assert run.summary["complete"] is False and len(run.frames["time"]) == 1


def test_nan_is_reported(small):
    prm = small.params.replace(gz=jnp.nan)
    with pytest.raises(jaxmps.SimulationError, match="NaN"):
        jaxmps.simulate(small, t_end=0.02, every=10, params=prm)


def test_rollout_matches_simulate_and_jit(small):
    run = jaxmps.simulate(small, t_end=0.03, every=10)
    tr = jax.jit(lambda p: jaxmps.rollout(small, p, 30, chunk=10))(small.params)
    np.testing.assert_allclose(np.asarray(tr["front"]), run.probes["front"][1], rtol=1e-12)
    np.testing.assert_allclose(np.asarray(tr["wall_pressure"]), run.probes["wall_pressure"][1],
                               rtol=1e-10, atol=1e-8)
    assert np.all(np.asarray(tr["status"]) == 0)


def test_vmap_over_parameters_equals_separate_runs(small):
    values = jnp.array([0.5, 1.0])
    f = jax.jit(lambda r: jaxmps.rollout(small, small.params.replace(relax=r), 12, chunk=6)["column_height"])
    batched = jax.jit(jax.vmap(f))(values)
    for k, r in enumerate(values):
        np.testing.assert_allclose(np.asarray(batched[k]), np.asarray(f(r)), rtol=1e-10)


def test_gradient_through_rollout_is_finite_and_matches_fd(small):
    """d(mean column height over 8 steps)/d(gz): the water falls faster with stronger gravity;
    the adjoint gradient agrees with a central difference in float64."""
    def loss(gz):
        tr = jaxmps.rollout(small, small.params.replace(gz=gz), 8, chunk=4)
        return jnp.mean(tr["column_height"])

    vg = jax.jit(jax.value_and_grad(loss))  # one compilation for the gradient and the FD
    g = vg(jnp.float64(-9.81))[1]
    h = 1e-4
    fd = (vg(jnp.float64(-9.81 + h))[0] - vg(jnp.float64(-9.81 - h))[0]) / (2 * h)
    assert np.isfinite(float(g)) and float(g) != 0.0
    assert float(g) == pytest.approx(float(fd), rel=1e-4)


def test_particles_leaving_the_domain_stop_the_run():
    """With out_of_domain=stop, water thrown out of the domain (gravity reversed here) stops the
    run with the cause; with the dam break's default (remove) it becomes counted ghosts."""
    kw = dict(dx=0.04, gz=60.0, domain_margin=0.0)
    with pytest.raises(jaxmps.SimulationError, match="left the simulation domain"):
        jaxmps.simulate(jaxmps.make_case("dam_break", out_of_domain="stop", **kw), t_end=0.3,
                        every=10)
    run = jaxmps.simulate(jaxmps.make_case("dam_break", **kw), t_end=0.3, every=10)
    assert run.summary["removed_particles"] > 0
    assert run.diagnostics["n_active"][-1] == run.diagnostics["n_active"][0] - run.summary[
        "removed_particles"]
    # the table lists active particles only (the step drops the ones it removes)
    idx, act = np.asarray(run.state.nbr.idx), np.asarray(run.state.active)
    assert act[idx[idx < len(act)]].all() and np.all(idx[~act[:len(idx)]] == len(act))


def test_multigrid_coarse_solve_steps_like_the_dense_one_and_resumes(small, tmp_path):
    """``coarse_solve="multigrid"`` (forced here on a case small enough to invert densely: its
    4 l0 aggregates and one coarser grid) gives the dense coarse solve's steps to the CG
    tolerance. Run files do not store its grids; a resume rebuilds them at its first step and
    continues as the uninterrupted run to the tolerance."""
    import json

    import h5py

    mg = jaxmps.make_case("dam_break", dx=0.04, coarse_solve="multigrid")
    caps = mg.cfg.coarse_capacities
    assert len(caps) == 2 and caps[0] == small.cfg.coarse_capacity > caps[1]
    full = jaxmps.simulate(mg, t_end=0.1, every=10)
    dense = jaxmps.simulate(small, t_end=0.1, every=10)
    assert full.summary["steps"] == dense.summary["steps"] == 100
    np.testing.assert_allclose(np.asarray(full.state.position), np.asarray(dense.state.position),
                               rtol=0, atol=1e-7)
    it_mg = np.mean(full.diagnostics["cg_iterations"][1])
    it_d = np.mean(dense.diagnostics["cg_iterations"][1])
    assert it_d <= it_mg <= 1.3 * it_d
    path = str(tmp_path / "mg.h5")
    jaxmps.simulate(mg, t_end=0.05, every=10, out=path)
    with h5py.File(path, "a") as f:  # the same run, asked for twice the steps
        assert not [k for k in f["checkpoint/slot0"] if k.startswith("coarse.levels")]
        info = json.loads(f.attrs["resume"])
        info["n_steps"] = 100
        f.attrs["resume"] = json.dumps(info)
    jaxmps.resume(path)
    run = jaxmps.io.load(path)
    assert run.summary["steps"] == 100 and run.summary["complete"] is True
    np.testing.assert_allclose(run.frames["position"][-1], np.asarray(full.state.position),
                               rtol=0, atol=1e-7)
