"""Input checks of the kinematics: batches of poses, real arrays, finite results.

Every function of :mod:`pru_upr.kinematics` takes one pose of shape (3,) or a batch (N, 3)
through :func:`as_batch` and gives its result back with :func:`squeeze`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pru_upr.errors import InputError

Array = NDArray[np.float64]

#: One workspace condition over a batch: ``(bad_mask, condition, limb, values, limit, description)``.
WorkspaceCheck = tuple[NDArray[np.bool_], str, int | None, Array, float | tuple[float, float], str]

#: Arrays up to this many entries are checked for finiteness entry by entry in Python.
_SMALL = 24

#: dtype kinds accepted as numbers: signed and unsigned integers, floats. Booleans, complex
#: numbers, strings and objects are refused rather than converted.
_NUMERIC_KINDS = frozenset("iuf")


def as_batch(x: ArrayLike, name: str, width: int = 3) -> tuple[Array, bool]:
    """Validate an array of shape (width,) or (N, width); return it as (N, width) and a flag.

    The result is read-only. A read-only float64 array is used as it is (no copy: nothing here
    writes to it); anything else is copied.

    Raises:
        InputError: Wrong shape, empty, non-finite entries, or entries that are not real
            numbers (booleans, complex numbers, strings, objects).
    """
    if isinstance(x, np.ndarray) and x.dtype == np.float64:
        if x.flags.writeable:
            a = x.copy()  # one call: the dtype needs no check
            a.setflags(write=False)
        else:
            a = x
    else:
        a = real_array(x, name)
        a.setflags(write=False)
    single = a.ndim == 1
    if single:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != width or a.shape[0] == 0:
        raise InputError(
            f"{name} must have shape ({width},) or (N, {width}) with N >= 1, got {np.shape(x)}",
            name=name,
            shape=tuple(np.shape(x)),
        )
    # a few entries (one sample, the per-tick case) are checked faster in Python than by two numpy calls
    finite = all(map(math.isfinite, a.flat)) if a.size <= _SMALL else bool(np.isfinite(a).all())
    if not finite:
        i, j = np.argwhere(~np.isfinite(a))[0]
        where = f"{name}[{j}]" if single else f"{name}[{i}, {j}]"
        raise InputError(f"{where} is {a[i, j]}; every entry must be finite", name=name, shape=a.shape)
    return a, single


def real_array(x: ArrayLike, name: str) -> Array:
    """A float64 copy of ``x``, refusing what numpy would silently convert.

    Booleans (True would become 1.0), complex numbers (the imaginary part would be dropped),
    strings and Python objects are refused; ints and floats of any width are converted.

    Raises:
        InputError: ``x`` holds anything but real numbers, or is ragged.
    """
    try:
        raw = np.asarray(x)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be an array of real numbers, got {x!r:.80}", name=name) from exc
    if raw.dtype.kind not in _NUMERIC_KINDS:
        what = {"b": "booleans", "c": "complex numbers", "U": "strings", "S": "bytes", "O": "Python objects"}
        kind = what.get(raw.dtype.kind, f"dtype {raw.dtype}")
        raise InputError(
            f"{name} must hold real numbers (int or float), got {kind}: {x!r:.80}",
            name=name,
            shape=tuple(raw.shape),
        )
    return np.array(raw, dtype=np.float64, copy=True)


def require_finite(result: Array, what: str, inputs: dict[str, Array]) -> None:
    """Raise InputError when a computed (N, ...) result has a non-finite entry.

    Finite inputs can still overflow (rates of 1e200 rad/s); the error names the first such
    sample and the largest magnitude of each input there.

    Args:
        result: (N, ...) values computed from the inputs.
        what: What the result is ("actuator forces").
        inputs: The (N, k) inputs by name, for the message.
    """
    bad = ~np.isfinite(result.reshape(result.shape[0], -1)).all(axis=1)
    if not bad.any():
        return
    i = int(np.argmax(bad))
    sizes = ", ".join(
        f"max |{k}| = {float(np.max(np.abs(v[i if v.shape[0] > 1 else 0]))):.3g}" for k, v in inputs.items()
    )
    raise InputError(
        f"sample {i}: the {what} are not finite in float64 ({sizes}); the motion is too fast or the "
        "load too large to compute",
        name=next(iter(inputs)),
        shape=tuple(result.shape),
    )


def initial_state(eta0: ArrayLike, eta_dot0: ArrayLike | None) -> tuple[Array, Array]:
    """One initial pose and rate of a simulation, (3,) each (a rate of None is zero).

    Raises:
        InputError: Not one pose of shape (3,), or not finite.
    """
    e0, single = as_batch(eta0, "eta0")
    if not single:
        raise InputError("simulate takes one initial pose of shape (3,)", name="eta0", shape=e0.shape)
    if eta_dot0 is None:
        return e0[0], np.zeros(3)
    ed, one = as_batch(eta_dot0, "eta_dot0")
    if not one:
        raise InputError("eta_dot0 must have shape (3,)", name="eta_dot0", shape=ed.shape)
    return e0[0], ed[0]


def squeeze(a: Array, single: bool) -> Array:
    """``a[0]`` for a single pose, else ``a`` (undo the batch axis of :func:`as_batch`)."""
    return a[0] if single else a


def matching(x: ArrayLike, ref: Array, name: str) -> Array:
    """Rates or accelerations (3,) or (N, 3) checked against the checked poses ``ref`` (N, 3).

    One row is broadcast to N. Raises :class:`~pru_upr.errors.InputError` on a bad shape, a
    non-finite value or a different number of samples.
    """
    a, _ = as_batch(x, name)
    if a.shape[0] == 1 and ref.shape[0] > 1:
        a = np.broadcast_to(a, ref.shape)
    if a.shape != ref.shape:
        raise InputError(f"{name} has {a.shape[0]} samples but eta has {ref.shape[0]}", name=name, shape=a.shape)
    return a
