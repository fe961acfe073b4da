"""Reference sweep: the recurrence written plainly, vectorised over anti-diagonal planes."""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..grid import COMBINE_MODES, DEFAULT_COMBINE, DEFAULT_EXCLUDE_SELF, N_OCTANTS, OCTANT_SIGNS, combine_lambda


def _willmott(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    return (a + b + c - a * b * c) / 3.0


def _average(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    return (a + b + c) / 3.0


def _max(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    return np.maximum(a, np.maximum(b, c))


def _blend(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    return (a + b + c - 0.25 * a * b * c) / 3.0


def _scaled(a: np.ndarray, b: np.ndarray, c: np.ndarray, lam: float = 1.0) -> np.ndarray:
    # lam comes from aogpu.grid.combine_lambda(resolution); sweep() binds it.
    return (a + b + c - lam * a * b * c) / 3.0


#: Combine functions by name, the same set and order as ``aogpu.grid.COMBINE_MODES``.
COMBINE_FUNCTIONS: dict[str, Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]] = {
    "willmott": _willmott,
    "average": _average,
    "max": _max,
    "blend": _blend,
    "scaled": _scaled,
}
assert tuple(COMBINE_FUNCTIONS) == COMBINE_MODES


def _flip_axes(octant: int) -> tuple[int, ...]:
    # Array axes are (z, y, x); flip those whose sign is -1 so every sweep runs toward +.
    return tuple(2 - axis for axis in range(3) if OCTANT_SIGNS[octant, axis] < 0)


def sweep_positive(seed: np.ndarray, combine: Callable, exclude_self: bool = False) -> np.ndarray:
    """One sweep toward +x, +y, +z over seeds (nz, ny, nx); returns the swept values.

    ``exclude_self``: return what each cell's upstream neighbours show it, ``C(a, b, c)``,
    instead of ``v = w + (1 - w) * C(a, b, c)`` (Willmott's self-occlusion-free variant; the
    recurrence itself is unchanged, since ``a' = seed_a + (1 - seed_a) * out_a`` is ``v_a``).
    """
    nz, ny, nx = seed.shape
    padded = np.zeros((nz + 1, ny + 1, nx + 1))  # a zero border stands for "outside the grid"
    z, y, x = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    plane = (x + y + z).ravel()
    order = np.argsort(plane, kind="stable")
    n_planes = nx + ny + nz - 2
    starts = np.searchsorted(plane[order], np.arange(n_planes + 1))
    zs, ys, xs = z.ravel()[order], y.ravel()[order], x.ravel()[order]
    w_all = seed.ravel()[order]
    seen_out = np.zeros((nz, ny, nx)) if exclude_self else None
    # Cells on plane x + y + z = k depend only on plane k - 1, so each plane is one step.
    for k in range(n_planes):
        s = slice(starts[k], starts[k + 1])
        zz, yy, xx, w = zs[s], ys[s], xs[s], w_all[s]
        a = padded[zz + 1, yy + 1, xx]
        b = padded[zz + 1, yy, xx + 1]
        c = padded[zz, yy + 1, xx + 1]
        seen = combine(a, b, c)
        padded[zz + 1, yy + 1, xx + 1] = w + (1.0 - w) * seen
        if seen_out is not None:
            seen_out[zz, yy, xx] = seen
    return seen_out if seen_out is not None else padded[1:, 1:, 1:]


def sweep(seeds: np.ndarray, combine: str = DEFAULT_COMBINE, exclude_self: bool = DEFAULT_EXCLUDE_SELF) -> np.ndarray:
    """All 8 sweeps: seeds (8, nz, ny, nx) in [0, 1] to swept values (8, nz, ny, nx) float64."""
    fn = COMBINE_FUNCTIONS[combine]
    if combine == "scaled":
        nz, ny, nx = seeds.shape[1:]
        lam = combine_lambda((nx, ny, nz))
        fn = lambda a, b, c: _scaled(a, b, c, lam)  # noqa: E731
    out = np.empty(seeds.shape, dtype=np.float64)
    for o in range(N_OCTANTS):
        axes = _flip_axes(o)
        flipped = np.flip(np.asarray(seeds[o], dtype=np.float64), axis=axes) if axes else seeds[o]
        v = sweep_positive(np.asarray(flipped, dtype=np.float64), fn, exclude_self)
        out[o] = np.flip(v, axis=axes) if axes else v
    return out
