"""Array type aliases and the detector protocol used in signatures."""

from typing import Protocol

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


class Detector(Protocol):
    """What every streaming detector does (STYLE section 4).

    ``update(x)`` consumes one sample and returns an immutable snapshot; ``reset()``
    forgets everything; the running sums live in private attributes.
    """

    def update(self, x: float) -> object: ...

    def reset(self) -> None: ...
