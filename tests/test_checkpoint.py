"""Atomic checkpoints (crash safety, trimming, mismatch errors) and exact resume of a training run."""

import os
import zipfile

import jax
import numpy as np
import pytest

from conftest import SMALL, cached_compile_run
from maritime_jax.training import checkpoint
from maritime_jax.training import runs as runs_mod
from maritime_jax.training.runs import CHECKPOINT_FILE, METRICS_FILE, run_training


def tree(scale=1.0):
    return {"a": np.arange(6, dtype=np.float32).reshape(2, 3) * scale, "b": {"c": np.int32(7), "d": np.ones(4, bool)},
            "buf": np.arange(20, dtype=np.float32).reshape(10, 2) * scale}


def assert_trees_equal(x, y):
    lx, tx = jax.tree_util.tree_flatten(x)
    ly, ty = jax.tree_util.tree_flatten(y)
    assert tx == ty
    for a, b in zip(lx, ly):
        a, b = np.asarray(a), np.asarray(b)
        assert a.dtype == b.dtype and a.shape == b.shape
        np.testing.assert_array_equal(a, b)


def litter(directory):
    return [n for n in os.listdir(directory) if n.startswith(".ckpt-") or n.endswith(".tmp")]


# ----------------------------------------------------------------------------- atomic writes


def test_round_trip_with_trim_and_meta(tmp_path):
    p = str(tmp_path / "c.npz")
    checkpoint.save(p, tree(), meta={"step": 3}, trim={"['buf']": 4})
    with np.load(p) as z:
        assert z["['buf']"].shape == (4, 2)  # only the filled rows are stored
    back = checkpoint.load(p, tree(0.0))
    want = tree()
    want["buf"][4:] = 0.0  # zero-padded back to the template's shape
    assert_trees_equal(back, want)
    assert checkpoint.read_meta(p) == {"step": 3}
    assert litter(tmp_path) == []


class Boom(Exception):
    pass


@pytest.mark.parametrize("exc", [OSError("No space left on device"), KeyboardInterrupt()])
def test_crash_mid_write_keeps_previous_checkpoint(tmp_path, monkeypatch, exc):
    p = str(tmp_path / "c.npz")
    checkpoint.save(p, tree(), meta={"gen": 1})
    before = open(p, "rb").read()
    real_savez = np.savez

    def half_savez(f, **arrays):  # write part of a valid archive into the temp file, then die
        real_savez(f, **arrays)
        f.seek(0)
        f.truncate(100)
        raise exc

    monkeypatch.setattr(np, "savez", half_savez)
    with pytest.raises(type(exc)):
        checkpoint.save(p, tree(2.0), meta={"gen": 2})
    monkeypatch.undo()
    assert open(p, "rb").read() == before  # the old file, byte for byte
    assert_trees_equal(checkpoint.load(p, tree(0.0)), tree())
    assert checkpoint.read_meta(p) == {"gen": 1}
    assert litter(tmp_path) == []  # the temp file is gone
    assert sorted(os.listdir(tmp_path)) == ["c.npz"]


def test_crash_at_rename_keeps_previous_checkpoint(tmp_path, monkeypatch):
    p = str(tmp_path / "c.npz")
    checkpoint.save(p, tree())
    before = open(p, "rb").read()

    def no_replace(src, dst):
        assert os.path.exists(src) and os.path.getsize(src) > 0  # the full new file was written first
        raise OSError("power cut")

    monkeypatch.setattr(os, "replace", no_replace)
    with pytest.raises(OSError, match="power cut"):
        checkpoint.save(p, tree(3.0))
    monkeypatch.undo()
    assert open(p, "rb").read() == before and litter(tmp_path) == []
    checkpoint.save(p, tree(3.0))  # and a later save works and replaces it
    assert_trees_equal(checkpoint.load(p, tree(0.0)), tree(3.0))


def test_torn_file_is_never_visible(tmp_path):
    """A reader sees only complete archives: the target is always a valid zip during repeated saves."""
    p = str(tmp_path / "c.npz")
    for i in range(5):
        checkpoint.save(p, tree(float(i)))
        assert zipfile.is_zipfile(p)
        assert_trees_equal(checkpoint.load(p, tree(0.0)), tree(float(i)))
    assert litter(tmp_path) == []


# ----------------------------------------------------------------------------- mismatch errors


def test_mismatch_errors(tmp_path):
    p = str(tmp_path / "c.npz")
    checkpoint.save(p, tree(), trim={"['buf']": 4})
    bad_shape = tree()
    bad_shape["a"] = np.zeros((3, 3), np.float32)
    with pytest.raises(ValueError, match=r"entry \['a'\] has shape \(2, 3\) float32, expected \(3, 3\) float32"):
        checkpoint.load(p, bad_shape)
    bad_dtype = tree()
    bad_dtype["a"] = np.zeros((2, 3), np.float64)
    with pytest.raises(ValueError, match="expected"):
        checkpoint.load(p, bad_dtype)
    extra = tree()
    extra["z"] = np.zeros(1)
    with pytest.raises(ValueError, match=r"no entry \['z'\]"):
        checkpoint.load(p, extra)
    narrow = tree()
    narrow["buf"] = np.zeros((10, 3), np.float32)  # a trimmed leaf of another width
    with pytest.raises(ValueError, match=r"\['buf'\]"):
        checkpoint.load(p, narrow)
    small = tree()
    small["buf"] = np.zeros((3, 2), np.float32)  # fewer rows than the checkpoint holds
    with pytest.raises(ValueError, match=r"\['buf'\]"):
        checkpoint.load(p, small)


def test_foreign_files_are_rejected_with_value_error(tmp_path):
    other = str(tmp_path / "other.npz")
    np.savez(other, a=np.zeros(3))  # a valid npz, but not a checkpoint
    with pytest.raises(ValueError, match="not a maritime-jax-checkpoint-v1 file"):
        checkpoint.load(other, tree())
    p = str(tmp_path / "c.npz")
    checkpoint.save(p, tree())
    z = dict(np.load(p))
    z["__header__"] = np.frombuffer(b'{"format": "something-else", "meta": {}, "trim": {}}', np.uint8)
    np.savez(p, **z)
    with pytest.raises(ValueError, match="not a maritime-jax-checkpoint-v1 file"):
        checkpoint.load(p, tree())


# ----------------------------------------------------------------------------- TrainState and resume


CFG = SMALL.replace(chunk_episodes=5)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """An uninterrupted run and a run stopped after one chunk then resumed (same chunk_episodes)."""
    mp = pytest.MonkeyPatch()
    mp.setattr(runs_mod, "compile_run", cached_compile_run)
    try:
        d_full = str(tmp_path_factory.mktemp("full"))
        d_res = str(tmp_path_factory.mktemp("resumed"))
        ts_full, sum_full = run_training(CFG, d_full, progress=False)
        ts_part, sum_part = run_training(CFG, d_res, progress=False, stop_after_chunks=1)
        part_metrics = open(os.path.join(d_res, METRICS_FILE), "rb").read()
        part_ckpt = checkpoint.load(os.path.join(d_res, CHECKPOINT_FILE), _template(CFG))
        ts_res, sum_res = run_training(CFG, d_res, resume=True, progress=False)
    finally:
        mp.undo()
    return dict(d_full=d_full, d_res=d_res, ts_full=ts_full, ts_part=ts_part, ts_res=ts_res, part_ckpt=part_ckpt,
                part_metrics=part_metrics, sum_full=sum_full, sum_res=sum_res, sum_part=sum_part)


def _template(cfg):
    from maritime_jax.training import config as C
    from maritime_jax.training.loop import make_train

    init, _, _ = make_train(cfg)
    shapes = jax.eval_shape(init, jax.random.PRNGKey(cfg.seed), C.hyperparams(cfg))
    return jax.tree_util.tree_map(lambda s: np.zeros(s.shape, s.dtype), shapes)


def test_train_state_round_trip_with_trimmed_buffer(runs):
    ts = runs["ts_part"]
    size = int(ts.buffer.size)
    assert 0 < size < CFG.buffer_size  # a partly filled buffer...
    assert_trees_equal(runs["part_ckpt"], jax.device_get(ts))  # ...restored exactly (zeros beyond size)
    with np.load(os.path.join(runs["d_full"], CHECKPOINT_FILE)) as z:
        data = z[".buffer.data"]
        assert data.shape == (int(runs["ts_full"].buffer.size), runs["ts_full"].buffer.data.shape[1])
    full = checkpoint.load(os.path.join(runs["d_full"], CHECKPOINT_FILE), _template(CFG))
    assert_trees_equal(full, jax.device_get(runs["ts_full"]))
    assert checkpoint.read_meta(os.path.join(runs["d_full"], CHECKPOINT_FILE))["completed"] == CFG.episodes


def test_stopped_run_really_stopped_early(runs):
    assert 0 < int(runs["ts_part"].completed) < CFG.episodes
    rows = runs["part_metrics"].decode().strip().splitlines()[1:]
    assert len(rows) == int(runs["ts_part"].completed)


def test_resume_equals_uninterrupted_run_exactly(runs):
    assert_trees_equal(jax.device_get(runs["ts_res"]), jax.device_get(runs["ts_full"]))
    m_full = open(os.path.join(runs["d_full"], METRICS_FILE), "rb").read()
    m_res = open(os.path.join(runs["d_res"], METRICS_FILE), "rb").read()
    assert m_full == m_res
    assert len(m_full.decode().strip().splitlines()) == CFG.episodes + 1
    assert m_full.startswith(runs["part_metrics"]) and len(m_full) > len(runs["part_metrics"])  # same first rows
    for k in ("episodes", "env_steps", "updates", "success_rate_last_500"):
        assert runs["sum_res"][k] == runs["sum_full"][k]
    assert litter(runs["d_res"]) == [] and litter(runs["d_full"]) == []


def test_resume_refuses_a_different_config(runs):
    with pytest.raises(runs_mod.RunDirError, match="config differs .* in batch_size"):
        run_training(CFG.replace(batch_size=64), runs["d_res"], resume=True, progress=False)
