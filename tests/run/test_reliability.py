"""Runs survive kills: the run file stays readable, and --resume continues from the last
checkpoint to the same result as an uninterrupted run."""
import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

import jaxmps
from jaxmps.cli import main

ARGS = ["dam_break", "--dx", "0.04", "--t-end", "1.0", "--every", "10", "--quiet"]


def _checkpoint_step(path):
    try:
        with h5py.File(path, "r", libver="latest", swmr=True) as f:
            meta = np.asarray(f["checkpoint/meta"])
            return int(meta[1]) if meta[0] >= 0 else -1
    except (OSError, KeyError):
        return -1


@pytest.fixture(scope="module")
def killed_run(tmp_path_factory):
    """A CLI run killed with SIGKILL after its first checkpoint (step 100 of 1000)."""
    path = str(tmp_path_factory.mktemp("kill") / "killed.h5")
    proc = subprocess.Popen([sys.executable, "-m", "jaxmps", "run", *ARGS, "--out", path],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    t0 = time.time()
    while time.time() - t0 < 300:
        if os.path.exists(path) and _checkpoint_step(path) >= 100:
            break
        if proc.poll() is not None:
            pytest.fail(f"run ended before it could be killed: {proc.stderr.read().decode()}")
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    return path


def test_killed_run_file_is_readable(killed_run):
    run = jaxmps.io.load(killed_run)
    assert run.summary["complete"] is False
    n = len(run.frames["time"])
    assert n >= 11  # the initial frame and the ten before the checkpoint
    assert run.frames["position"].shape[0] == n
    t, v = run.probes["front"]
    assert len(t) == len(v) >= 100 and np.all(np.diff(t) > 0)


@pytest.fixture(scope="module")
def uninterrupted():
    return jaxmps.simulate(jaxmps.make_case("dam_break", dx=0.04), t_end=1.0, every=10)


def _edited_copy(path: str, copy: str, edit) -> str:
    """``copy`` of the run file ``path`` with ``edit(group)`` applied to both checkpoint slots
    (the shape of a file that an older jaxmps wrote)."""
    with h5py.File(path, "r", libver="latest", swmr=True) as src, \
            h5py.File(copy, "w", libver="latest") as dst:
        for key in src:
            src.copy(key, dst)
        dst.attrs.update(src.attrs)
        for slot in ("slot0", "slot1"):
            edit(dst[f"checkpoint/{slot}"])
    return copy


def test_resume_of_a_file_without_near_counts(killed_run, uninterrupted, tmp_path):
    """A run file from before the near-first table (no nbr.near_count) resumes: the table is
    rebuilt where it was built, the same pairs in near-first order."""
    def drop(checkpoint):
        del checkpoint["nbr.near_count"]

    old = _edited_copy(killed_run, str(tmp_path / "old.h5"), drop)
    jaxmps.resume(old)
    run = jaxmps.io.load(old)
    assert run.summary["complete"] is True and run.summary["steps"] == 1000
    # the same pairs summed in another order: rounding, grown over 900 steps of a splash
    np.testing.assert_allclose(run.frames["position"][-1],
                               np.asarray(uninterrupted.state.position), rtol=0, atol=1e-6)


def test_resume_keeps_the_density_measure_a_file_was_written_with(killed_run, tmp_path):
    """The run file names its density measure; one written before that was a choice (no
    div_correction among its parameters) used the PND and resumes with it, not with qmps's
    Wendland density of today."""
    assert jaxmps.io.load(killed_run).settings["density"] == "wendland"

    def older(path):
        import json
        with h5py.File(path, "a", libver="latest") as f:
            info = json.loads(f.attrs["resume"])
            del info["params"]["div_correction"]
            f.attrs["resume"] = json.dumps(info)
        return path

    old = older(_edited_copy(killed_run, str(tmp_path / "pnd.h5"), lambda g: None))
    jaxmps.resume(old)
    run = jaxmps.io.load(old)
    assert run.summary["complete"] is True and run.settings["density"] == "pnd"


def test_resume_refuses_a_file_of_another_slot_order(killed_run, tmp_path):
    """A run file whose slots hold other kinds than the case builds now (an older jaxmps kept
    dummies among the walls) is refused with the cause, not resumed with mixed-up particles."""
    def reorder(checkpoint):
        checkpoint["kind"][...] = np.roll(checkpoint["kind"][...], 1)

    old = _edited_copy(killed_run, str(tmp_path / "order.h5"), reorder)
    with pytest.raises(jaxmps.io.RunFileError, match="slot order"):
        jaxmps.resume(old)


def test_resume_equals_uninterrupted_run(killed_run, uninterrupted, capsys):
    step = _checkpoint_step(killed_run)
    assert 100 <= step < 1000  # killed mid-run
    assert main(["run", "dam_break", "--resume", killed_run, "--quiet"]) == 0
    resumed = jaxmps.io.load(killed_run)
    assert resumed.summary["complete"] is True and resumed.summary["steps"] == 1000
    assert resumed.summary["resumed_from_step"] == step
    ref = uninterrupted
    np.testing.assert_allclose(resumed.frames["position"][-1], np.asarray(ref.state.position),
                               rtol=0, atol=1e-12)
    t, v = resumed.probes["wall_pressure"]
    np.testing.assert_allclose(t, ref.probes["wall_pressure"][0], rtol=1e-12)
    np.testing.assert_allclose(v, ref.probes["wall_pressure"][1], rtol=1e-9, atol=1e-6)
    assert len(resumed.frames["time"]) == 101
    folder = os.path.dirname(killed_run)
    assert sorted(os.listdir(folder)) == ["killed.h5", "killed.xdmf"]  # no temporary left over
    assert open(os.path.join(folder, "killed.xdmf")).read().count('GridType="Uniform"') == 101


def test_resume_refuses_bad_files(tmp_path, capsys):
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"\x89HDF\r\n garbage")
    assert main(["run", "dam_break", "--resume", str(junk)]) == 2
    assert main(["run", "dam_break", "--resume", str(tmp_path / "missing.h5")]) == 2
    err = capsys.readouterr().err
    assert "not a readable HDF5 file" in err and "does not exist" in err


def test_the_test_suites_compilation_cache_is_pruned_to_its_newest_entries(tmp_path):
    """conftest keeps the persistent XLA cache to a size: the oldest-written files go first."""
    from conftest import prune_xla_cache

    for i in range(5):  # 100 bytes each; entry0 written first, entry4 last
        f = tmp_path / f"entry{i}-cache"
        f.write_bytes(b"x" * 100)
        os.utime(f, (1e9 + 3600 * i, 1e9 + 3600 * i))
    assert prune_xla_cache(str(tmp_path), max_bytes=250) == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["entry3-cache", "entry4-cache"]
    assert prune_xla_cache(str(tmp_path / "missing")) == 0
