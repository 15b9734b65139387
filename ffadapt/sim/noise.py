"""The noise of a run: rows of standard normal numbers that both backends read.

Every random draw of the sensor and actuator models comes from a :class:`NoiseStream`: one
row of ``width`` standard normal numbers per control sample, in a layout each model states
(which number is which noise), drawn by ``numpy.random.default_rng(seed)`` in blocks of
``block_rows`` rows as they are needed. The Python models read it row by row
(:meth:`NoiseStream.next`), the compiled core a block at a time (:meth:`NoiseStream.block`,
through its own stream of the same seed), so that a run is the same run on both backends,
noise included. Row ``k`` is sample ``k``'s noise whatever the levels: a level scales its
numbers and changes no other.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import ConfigError

#: rows drawn at a time (about 0.2 ms of numpy per block for a 7-joint arm's sensors)
BLOCK_ROWS = 1024


class NoiseStream:
    """The standard normal rows of one model over a run (module docstring).

    Args:
        seed: seed of ``numpy.random.default_rng`` (a whole number >= 0).
        width: numbers per row (per sample), >= 0.
        block_rows: rows per block (>= 1); the stream is the same for any value.

    :meth:`reset` starts over (same seed, same rows).
    """

    def __init__(self, seed: int, width: int, block_rows: int = BLOCK_ROWS) -> None:
        """Check the seed and sizes; start at the first row."""
        for name, value, low in (("seed", seed, 0), ("width", width, 0),
                                 ("block_rows", block_rows, 1)):  # fmt: skip
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
                raise ConfigError(f"noise {name} {value!r}: expected a whole number >= {low}")
            if value < low:
                raise ConfigError(f"noise {name} {value!r}: expected a whole number >= {low}")
        self.seed = int(seed)
        self.width = int(width)
        self.block_rows = int(block_rows)
        self.reset()

    def reset(self) -> None:
        """Start over: the seed's first row comes next."""
        self._rng = np.random.default_rng(self.seed)
        self._rows = np.empty((0, self.width))
        self._next = 0

    def block(self) -> np.ndarray:
        """The next ``(block_rows, width)`` rows of the stream."""
        return self._rng.standard_normal((self.block_rows, self.width))

    def next(self) -> np.ndarray:
        """The next row, ``(width,)``."""
        if self._next == len(self._rows):
            self._rows = self.block()
            self._next = 0
        row = self._rows[self._next]
        self._next += 1
        return row


def row_layout(sizes: tuple[tuple[str, int], ...]) -> dict[str, slice]:
    """The slices of a noise row holding each named noise, laid out in order of ``sizes``."""
    out, start = {}, 0
    for name, size in sizes:
        out[name] = slice(start, start + size)
        start += size
    return out
