"""The random numbers a user's system draws, seeded per run and kept apart from stlctl's own.

A user's stochastic system (``docs/robots.md``) draws its noise from the global generators a
Python programmer reaches for: numpy's (``np.random.normal``), Python's ``random`` and torch's
(``torch.randn``). Left alone, what it drew would depend on everything else that used those
generators before it in the process: an evaluation episode's noise on which worker ran it and how
many episodes it ran first, a resumed collection's on where the run was interrupted, a
``stlctl.gym`` episode's on nothing that ``reset(seed=...)`` controls. So stlctl gives each run of
a user's system its own stream, seeded from the run's identity (:class:`RunRandomness`): it is
swapped into the global generators for the time of every call into the user's code and swapped
out again after, so stlctl's own draws (network initialisation, dropout) are the same as without it.
"""

from __future__ import annotations

import random
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import torch


class RunRandomness:
    """The global generators' states of one run of a user's system, from ``seed`` (``0 <= seed < 2**32``)."""

    def __init__(self, seed: int) -> None:
        seed = int(seed) % 2**32  # numpy's legacy generator takes 32 bits
        self.states: tuple[Any, Any, torch.Tensor] = (
            np.random.RandomState(seed).get_state(),
            random.Random(seed).getstate(),
            torch.Generator().manual_seed(seed).get_state(),
        )

    @contextmanager
    def active(self) -> Iterator[None]:
        """The run's streams in numpy's, Python's and torch's global generators, where they left off;
        the caller's streams back afterwards (whatever the user's code raised)."""
        theirs = (np.random.get_state(), random.getstate(), torch.get_rng_state())
        _set(self.states)
        try:
            yield
        finally:
            self.states = (np.random.get_state(), random.getstate(), torch.get_rng_state())
            _set(theirs)


def _set(states: tuple[Any, Any, torch.Tensor]) -> None:
    np.random.set_state(states[0])
    random.setstate(states[1])
    torch.set_rng_state(states[2])


def _digest() -> tuple[Any, ...]:
    np_state = np.random.get_state()
    return (np_state[1].tobytes(), *np_state[2:], random.getstate(), torch.get_rng_state().numpy().tobytes())


@contextmanager
def watch(drew: list[bool]) -> Iterator[None]:
    """Append to ``drew`` whether the code inside drew from a global generator. Swapping the streams
    costs about half a millisecond a call, so stlctl does it only for a class seen drawing when it is
    probed at load (``UserSystem.check_descriptor``): a deterministic one runs as fast as before."""
    before = _digest()
    try:
        yield
    finally:
        drew.append(_digest() != before)
