"""Atomic checkpoints of a whole training state pytree.

A checkpoint is one ``.npz`` holding every leaf of the pytree under its key path, plus a small JSON
header. It is written with :func:`maritime_jax.files.write_atomic` (temporary file, fsync, ``os.replace``,
directory fsync): a crash at any moment leaves either the previous checkpoint or the new one, never a
torn file. It is read without pickle (:func:`maritime_jax.files.read_npz`): garbage, a truncated file
or a foreign archive is a one-line ``ValueError``.

Leaves named in ``trim`` (the replay buffer's ``data``) are stored only up to a given number of rows
(the filled part) and zero-padded back on load, so an early checkpoint of a 1e6-row buffer costs what
the data in it costs.

Why not orbax-checkpoint: our state is one pytree of plain arrays on one host, restored into a
template we rebuild from the config; orbax's async managers, tensorstore layout and version-specific
APIs buy nothing here, while ~60 lines of numpy give atomicity, trimming and a format any numpy reads.
"""

from __future__ import annotations

import json

import jax
import numpy as np

from maritime_jax.files import one_line, read_npz, write_atomic

FORMAT = "maritime-jax-checkpoint-v1"
WHAT = "checkpoint"


def _key(path) -> str:
    return jax.tree_util.keystr(path)


def save(path: str, tree, meta: dict | None = None, trim: dict[str, int] | None = None,
         trim_axis: dict[str, int] | None = None) -> None:
    """Atomically write ``tree`` (any pytree of arrays) to ``path``.

    ``trim``: key -> rows kept along axis ``trim_axis[key]`` (default 0; a member-batched buffer
    trims its axis 1).
    """
    trim = trim or {}
    axes = {k: int(v) for k, v in (trim_axis or {}).items() if k in trim}
    leaves = jax.tree_util.tree_flatten_with_path(jax.device_get(tree))[0]
    arrays = {}
    for p, leaf in leaves:
        k = _key(p)
        a = np.asarray(leaf)
        if k in trim:
            a = a[(slice(None),) * axes.get(k, 0) + (slice(0, int(trim[k])),)]
        arrays[k] = a
    header = {"format": FORMAT, "meta": meta or {}, "trim": {k: int(v) for k, v in trim.items()}, "trim_axis": axes}
    arrays["__header__"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    write_atomic(path, lambda f: np.savez(f, **arrays))


def _header(path: str, z: dict) -> dict:
    raw = z.get("__header__")
    try:
        if raw is None or raw.dtype != np.uint8 or raw.ndim != 1:
            raise ValueError
        header = json.loads(raw.tobytes().decode())
        if not isinstance(header, dict) or header.get("format") != FORMAT:
            raise ValueError
        if not (isinstance(header.get("meta", {}), dict) and isinstance(header.get("trim", {}), dict)
                and isinstance(header.get("trim_axis", {}), dict)):
            raise ValueError
    except (ValueError, UnicodeDecodeError, RecursionError):
        raise ValueError(f"{path}: not a {FORMAT} file") from None
    return {"meta": {}, "trim": {}, "trim_axis": {}} | header


def read_meta(path: str) -> dict:
    """The ``meta`` dict saved with the checkpoint at ``path`` (one-line ``ValueError`` if unreadable)."""
    return _header(path, read_npz(path, WHAT)).get("meta", {})


def load(path: str, template):
    """Restore a pytree shaped like ``template`` from ``path``; raises a one-line ``ValueError`` on
    an unreadable file (no pickle is ever loaded) or any mismatch of keys, shapes or dtypes.

    ``template``'s leaves need only ``shape`` and ``dtype`` (arrays or ``jax.eval_shape`` output).
    """
    leaves, treedef = jax.tree_util.tree_flatten_with_path(template)
    z = read_npz(path, WHAT)
    header = _header(path, z)
    out = []
    for p, ref in leaves:
        k = _key(p)
        if k not in z:
            raise ValueError(f"{path}: checkpoint has no entry {k} (written by a different config?)")
        a, ref = z[k], jax.ShapeDtypeStruct(tuple(ref.shape), np.dtype(ref.dtype))
        if k in header["trim"]:
            a = _untrim(path, k, a, ref, header["trim_axis"].get(k, 0))
        if a.shape != ref.shape or a.dtype != ref.dtype:
            raise ValueError(f"{path}: entry {k} has shape {a.shape} {a.dtype}, expected {ref.shape} {ref.dtype}")
        out.append(a)
    return jax.tree_util.tree_unflatten(treedef, out)


def _untrim(path: str, k: str, a: np.ndarray, ref, axis) -> np.ndarray:
    """A trimmed leaf zero-padded back to ``ref``'s shape along ``axis``."""
    ok_axis = isinstance(axis, int) and not isinstance(axis, bool) and 0 <= axis < len(ref.shape)
    if (not ok_axis or a.ndim != len(ref.shape) or a.dtype != ref.dtype or a.shape[axis] > ref.shape[axis]
            or a.shape[:axis] + a.shape[axis + 1:] != ref.shape[:axis] + ref.shape[axis + 1:]):
        raise ValueError(f"{path}: entry {k} has shape {a.shape} {a.dtype}, expected at most {ref.shape} "
                         f"{ref.dtype} (trimmed along axis {one_line(repr(axis))[:20]})")
    full = np.zeros(ref.shape, ref.dtype)
    full[(slice(None),) * axis + (slice(0, a.shape[axis]),)] = a
    return full
