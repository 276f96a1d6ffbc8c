"""The one array-shape checker of the project.

Every public function that takes arrays checks them here, so that a wrong shape raises a
:class:`ValueError` naming the argument, the expected shape and the actual one.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

Dim = int | str | None


def check_shape(name: str, array: object, shape: Sequence[Dim], *, dtype=np.float64) -> np.ndarray:
    """Return ``array`` as an ndarray of ``dtype`` after checking its shape.

    Parameters
    ----------
    name : str
        Argument name, used in the error message.
    array : array_like
        The value to check.
    shape : sequence of int, str or None
        Expected shape. An int must match exactly; a str names a free dimension that must be
        equal wherever the same name is used within this call; ``None`` matches anything. A
        leading ``"*"`` allows any number of leading dimensions.
    dtype : numpy dtype or None
        Convert to this dtype (no conversion when None).

    Raises
    ------
    ValueError
        When the number of dimensions or a fixed size differs.
    """
    arr = np.asarray(array) if dtype is None else np.asarray(array, dtype=dtype)
    spec = list(shape)
    batch = bool(spec) and spec[0] == "*"
    if batch:
        spec = spec[1:]
    want = "(" + ", ".join("*" if d is None else str(d) for d in shape) + ")"
    if (batch and arr.ndim < len(spec)) or (not batch and arr.ndim != len(spec)):
        raise ValueError(f"{name}: expected shape {want}, got {arr.shape}")
    actual = arr.shape[arr.ndim - len(spec) :]
    names: dict[str, int] = {}
    for want_dim, got in zip(spec, actual, strict=True):
        if isinstance(want_dim, int) and want_dim != got:
            raise ValueError(f"{name}: expected shape {want}, got {arr.shape}")
        if isinstance(want_dim, str):
            if names.setdefault(want_dim, got) != got:
                raise ValueError(
                    f"{name}: expected shape {want} with equal '{want_dim}' dimensions, "
                    f"got {arr.shape}"
                )
    return arr
