"""Skills generalized to the perceived landmarks, kept while the landmarks stay.

Perception publishes the same landmarks until the scene changes, so consecutive
reproductions of a skill mostly ask for the same generalization. The
reproduction service generalizes once per skill (its decoded model), landmarks
(the values, to the bit) and settings, and reproduces every such request from
the same generalized model, which also keeps what its reproductions share (the
demonstrations' start hull and blend factors, :func:`tlgc.correspondence.shrink`):
on a spline skill that costs more than the generalization itself, unless the
landmarks moved the skill by a similarity (one or two landmarks, or all of
them rigidly), where the generalized model shares the skill's blend factors
(:mod:`tlgc._similar`). Landmarks
that move, even by noise, are a new generalization (the oldest kept one is
dropped); the model reproduced is the same either way, so every plan is the
same as without the cache.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Mapping

import numpy as np
import numpy.typing as npt

import tlgc
from tlgc.generalize import Method

__all__ = ["GeneralizedModels"]

#: Generalizations kept (a few skills in a few scenes; each holds its model).
SIZE = 4

_Landmarks = tuple[tuple[str, bytes], ...]
_Key = tuple[int, _Landmarks, _Landmarks, float, str, float]


class GeneralizedModels:
    """The last :data:`SIZE` results of :func:`tlgc.generalize_to_landmarks`.

    Safe across threads; ``hits`` and ``misses`` count the calls of :meth:`get`
    answered from the kept results and by a new generalization.
    """

    def __init__(self, size: int = SIZE) -> None:
        if size < 1:
            raise ValueError(f"size must be at least 1, got {size}")
        self.size = size
        self.hits = 0
        self.misses = 0
        self._lock = threading.Lock()
        self._kept: OrderedDict[
            _Key, tuple[tlgc.GeneralizedCylinder, tlgc.GeneralizedCylinder, list[str]]
        ] = OrderedDict()

    def get(
        self,
        model: tlgc.GeneralizedCylinder,
        source: Mapping[str, npt.ArrayLike],
        target: Mapping[str, npt.ArrayLike],
        *,
        min_shift: float,
        method: Method,
        regularization: float,
    ) -> tuple[tlgc.GeneralizedCylinder, list[str]]:
        """:func:`tlgc.generalize_to_landmarks`, once per model, landmarks and settings.

        Raises what it raises (an error is not kept).
        """
        key = (
            id(model),
            _frozen(source),
            _frozen(target),
            float(min_shift),
            method,
            float(regularization),
        )
        with self._lock:
            # A kept entry holds its model: no other live object has its id.
            kept = self._kept.get(key)
            if kept is not None:
                self._kept.move_to_end(key)
                self.hits += 1
                return kept[1], list(kept[2])
        generalized, moved = tlgc.generalize_to_landmarks(
            model,
            source,
            target,
            min_shift=min_shift,
            method=method,
            regularization=regularization,
        )
        with self._lock:
            self.misses += 1
            self._kept[key] = (model, generalized, list(moved))
            self._kept.move_to_end(key)
            while len(self._kept) > self.size:
                self._kept.popitem(last=False)
        return generalized, moved


def _frozen(landmarks: Mapping[str, npt.ArrayLike]) -> _Landmarks:
    """Return the landmarks as a key: names sorted, each position's float64 bytes."""
    return tuple(
        (name, np.asarray(landmarks[name], dtype=np.float64).tobytes())
        for name in sorted(landmarks)
    )
