"""Every random stream of a training run, named by what it is for.

All randomness of a run derives from its ``seed`` and the identity of the step that uses it
(``(seed, cycle, step)``), never from what ran before in the process: a resumed run produces the
same numbers as an uninterrupted one, and evaluation gives the same numbers for any worker count.
The numbers below (step ids, the salts ``1``, ``7``, ``11``, mode ids) are part of that contract:
changing one changes every result, so they live here, once, under names.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

STEP_IDS = {"init": 0, "model": 1, "policy": 2, "collect": 3, "eval": 4}
PHASE_IDS = {"init": 0, "collect": 1}  # a run's phase in the held-out split (anything else: 2)
MODE_IDS = {"cbf": 0, "no_cbf": 1}  # evaluation modes
SALT_COLLECT_FILTER = 1  # a collection run's filter masks, next to its initial state
SALT_START_POOL = 7  # the policy step's pool of initial states, next to its rollout stream
SALT_HELD_OUT = 11  # a data run's held-out transitions
SALT_ENSEMBLE = 13  # a filter ensemble member's bootstrap and training, next to the model step
SALT_SYSTEM = 17  # a system run's own randomness (a user's stochastic system), next to the run's identity


def _int(key: list[int]) -> int:
    return int(np.random.SeedSequence(key).generate_state(1)[0])


@dataclass(frozen=True)
class Seeds:
    """The random streams of the run seeded with ``seed``."""

    seed: int

    def key(self, cycle: int, step: str) -> list[int]:
        """The entropy of step ``step`` of cycle ``cycle`` (cycle 0: the initial data)."""
        return [int(self.seed), int(cycle), STEP_IDS[step]]

    def step_int(self, cycle: int, step: str) -> int:
        """One integer seed of a step (torch generators, the evaluation's starts)."""
        return _int(self.key(cycle, step))

    def torch(self, cycle: int, step: str, device: str | torch.device = "cpu") -> torch.Generator:
        """A torch generator of the step (on ``device``: dropout masks are drawn where the model lives)."""
        g = torch.Generator(device=device)
        g.manual_seed(self.step_int(cycle, step))
        return g

    def seed_globals(self, cycle: int, step: str) -> None:
        """Seed torch's and numpy's global generators (network initialisation, ``nn.Dropout``) for a
        step, so it gives the same result whether the run was interrupted before it or not."""
        torch.manual_seed(self.step_int(cycle, step))
        np.random.seed(self.step_int(cycle, step) % 2**32)

    # ------------------------------------------------------------ data collection
    def init_run(self, index: int) -> np.random.Generator:
        """Initial state and exploration noise of initial-data run ``index``."""
        return np.random.default_rng([*self.key(0, "init"), index])

    def collect_run(self, cycle: int, index: int) -> np.random.Generator:
        """Initial state of collection run ``index`` of ``cycle``."""
        return np.random.default_rng([*self.key(cycle, "collect"), index])

    def system_run(self, cycle: int, step: str, index: int) -> int:
        """The seed of the system's own randomness in run ``index`` of a data step (``init``, ``collect``)."""
        return _int([*self.key(cycle, step), index, SALT_SYSTEM])

    def collect_filter(self, cycle: int, index: int) -> int:
        """The filter's mask seed for collection run ``index`` of ``cycle``."""
        return _int([*self.key(cycle, "collect"), index, SALT_COLLECT_FILTER])

    # ------------------------------------------------------------ learning
    def held_out(self, phase: str, cycle: int, index: int) -> np.random.Generator:
        """Which transitions of a data run are held out from model training: from the run's identity
        alone, so a transition never changes sides as the data grow."""
        return np.random.default_rng([int(self.seed), PHASE_IDS.get(phase, 2), int(cycle), int(index),
                                      SALT_HELD_OUT])

    def ensemble_member(self, cycle: int, index: int) -> tuple[np.random.Generator, int]:
        """Bootstrap draw and training seed of member ``index`` of the filter's ensemble in ``cycle``."""
        key = [*self.key(cycle, "model"), SALT_ENSEMBLE, int(index)]
        return np.random.default_rng(key), _int([*key, 1])

    def policy_rollouts(self, cycle: int) -> np.random.Generator:
        """Initial-state draws of policy improvement in ``cycle``."""
        return np.random.default_rng(self.key(cycle, "policy"))

    def start_pool(self, cycle: int) -> np.random.Generator:
        """The pool of initial states policy improvement draws from in ``cycle``."""
        return np.random.default_rng([*self.key(cycle, "policy"), SALT_START_POOL])

    # ------------------------------------------------------------ evaluation
    def evaluation(self, cycle: int) -> int:
        """The seed of cycle ``cycle``'s evaluation (its starts and every episode's reseeding)."""
        return self.step_int(cycle, "eval")


def episode_seeds(eval_seed: int, index: int, mode: str) -> tuple[int, int]:
    """``(controller seed, filter seed)`` of evaluation episode ``index`` in ``mode``: from these
    three alone, whichever process runs the episode."""
    a, b = np.random.SeedSequence([int(eval_seed), int(index), MODE_IDS[mode]]).generate_state(2)
    return int(a), int(b)


def episode_system_seed(eval_seed: int, index: int) -> int:
    """The seed of the system's own randomness in evaluation episode ``index``: the same in both modes,
    so the runs with and without the filter meet the same noise."""
    return _int([int(eval_seed), int(index), SALT_SYSTEM])


def evaluation_starts(eval_seed: int) -> np.random.Generator:
    """The generator of an evaluation's initial states."""
    return np.random.default_rng(eval_seed)
