"""A Gymnasium environment for a spec on a robot: run any RL library on the task stlctl learns.

``stlctl.gym.make(spec, robot)`` returns a :class:`gymnasium.Env` (needs ``pip install
'stlctl[gym]'``):

* **observation**: the robot's state ``x_t`` (``Box(-inf, inf, (n,))``: the descriptors give no
  state bounds, and a learned policy may leave any box one could guess);
* **action**: a control in the descriptor's box (``Box(u_low, u_high)``); actions outside it are
  clipped, as stlctl's own runs clip them (wrap it in ``gymnasium.wrappers.RescaleAction`` for a
  ``[-1, 1]`` box);
* **episode**: ``reset`` draws ``x_0`` from the robot's initial distribution with the env's
  ``np_random`` (so ``reset(seed=s)`` is reproducible, a stochastic user system's noise included:
  it is seeded per episode, :mod:`stlctl.robots.randomness`), or takes ``options={"x0": [...]}``; the
  episode ends (``terminated``) after ``steps`` controls, by default the spec's horizon, so the
  trace ``x_0 .. x_T`` has the ``horizon + 1`` samples the formula reads. It is never truncated.
* **reward** (``reward=``), always the *classical* (min/max) robustness of ``task and safety``:

  - ``"terminal"`` (default): 0 on every step but the last, which gets ``rho(x_0 .. x_T)``;
    ``> 0`` exactly when the run satisfies the spec.
  - ``"dense"``: ``r_t = rho(held(x_0..x_t)) - rho(held(x_0..x_{t-1}))``, where ``held`` pads a
    prefix to ``T + 1`` samples by repeating its last state (the robot holds still from then on,
    as stlctl scores an emergency-stopped run). The rewards of an episode sum to
    ``rho(x_0..x_T) - rho(held(x_0))``: the terminal reward minus a term fixed by the start, so an
    undiscounted return ranks policies exactly as the terminal robustness does.

  The reward depends on the whole run, not only on ``x_t``: a memoryless policy cannot in general
  be optimal (stlctl's policy is an LSTM); give the agent memory or stack frames.
* **by id**: ``gymnasium.make("stlctl.gym:stlctl/STL-v0", spec=..., robot=..., reward=...)`` gives
  the same environment inside Gymnasium's standard wrappers, for tools that take an env id.
* **info**: ``{"t": t}`` on each step; on the last step also ``robustness`` (classical, of
  ``task and safety``), ``satisfied`` (``robustness > 0``), ``safety_robustness`` and ``unsafe``
  (a safety row violated somewhere on the run: ``safety_robustness < 0``), the definitions of
  ``stlctl eval``'s success and unsafe rates (without its emergency stop).
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import torch

from stlctl.errors import UserError
from stlctl.loop.episode import check_finite_state
from stlctl.resources import find_spec
from stlctl.robots.descriptor import RobotSpec, load_robot
from stlctl.spec import Spec, load_spec, parse_spec
from stlctl.spec.robustness import compile_formula

try:
    import gymnasium
    from gymnasium import spaces
except ImportError:  # the optional extra is not installed: make() says how to get it
    gymnasium = None

REWARDS = ("terminal", "dense")
ENV_ID = "stlctl/STL-v0"  # gymnasium.make("stlctl.gym:stlctl/STL-v0", spec=..., robot=...) imports this module
_Base: type = gymnasium.Env if gymnasium is not None else object
if gymnasium is not None and ENV_ID not in gymnasium.registry:
    gymnasium.register(ENV_ID, entry_point="stlctl.gym:make")


def make(spec: Spec | str | Path, robot: RobotSpec | str | Path, *, reward: str = "terminal",
         steps: int | None = None, dtype: Any = np.float32, render_mode: str | None = None,
         size: tuple[int, int] = (480, 360)) -> STLEnv:
    """The environment of ``spec`` (a ``.stl`` path, a packaged spec's name such as
    ``point_mass_reach``, spec text, or a :class:`Spec`) on
    ``robot`` (a name such as ``unicycle``, a descriptor path, or a loaded ``RobotSpec``).

    ``reward``: ``"terminal"`` or ``"dense"`` (module doc); ``steps``: controls per episode (default
    and minimum: the spec's horizon); ``dtype``: of observations and actions;
    ``render_mode``: ``None`` or ``"rgb_array"`` (for systems that can draw themselves), ``size``:
    its ``(width, height)``.
    """
    if gymnasium is None:
        raise UserError("stlctl.gym needs the gymnasium package: pip install 'stlctl[gym]' (or pip install "
                        "gymnasium)")
    rob = robot if isinstance(robot, RobotSpec) else load_robot(robot)
    return STLEnv(_spec(spec, rob), rob, reward=reward, steps=steps, dtype=dtype, render_mode=render_mode,
                  size=size)


class EpisodeOrderError(UserError, RuntimeError):
    """``step()`` before ``reset()`` or after the episode's last control."""


def _spec(spec: Spec | str | Path, robot: RobotSpec) -> Spec:
    if isinstance(spec, Spec):
        return spec
    core = getattr(spec, "core", None)
    if isinstance(core, Spec):  # the public stlctl.Spec (stlctl.load_spec): its text, checked on this robot
        return parse_spec(core.source.text, core.source.name, robot.signal_dims(), robot.dt)
    text = str(spec)
    if isinstance(spec, Path) or ("\n" not in text and (text.endswith(".stl") or Path(text).is_file())):
        return load_spec(text, robot)
    found = find_spec(text) if "=" not in text and "\n" not in text else None  # a packaged spec's name
    if found is not None:
        return load_spec(found, robot)
    return parse_spec(text, "<spec>", robot.signal_dims(), robot.dt)


class STLEnv(_Base):
    """One spec on one robot as a Gymnasium environment (see the module doc).

    Attributes besides Gymnasium's: ``stl_spec`` (the checked :class:`Spec`; ``spec`` is Gymnasium's
    EnvSpec), ``robot`` (the descriptor), ``system`` (the running simulation), ``steps`` (controls
    per episode); :meth:`robustness` gives the classical robustness of the trace so far, held.
    """

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(self, spec: Spec, robot: RobotSpec, *, reward: str = "terminal", steps: int | None = None,
                 dtype: Any = np.float32, render_mode: str | None = None, size: tuple[int, int] = (480, 360)) -> None:
        if reward not in REWARDS:
            raise UserError(f"stlctl.gym: reward must be one of {', '.join(REWARDS)}, got {reward!r}")
        if steps is not None and (not isinstance(steps, (int, np.integer)) or isinstance(steps, bool)):
            raise UserError(f"stlctl.gym: steps must be a whole number of controls, got {steps!r}")
        if steps is not None and steps < spec.horizon:
            raise UserError(f"stlctl.gym: steps={steps} is shorter than the spec's horizon ({spec.horizon} steps)")
        try:  # an integer dtype would truncate the states it observes
            floating = np.issubdtype(np.dtype(dtype), np.floating)
        except TypeError:
            floating = False
        if not floating:
            raise UserError(f"stlctl.gym: dtype must be a floating-point type (np.float32, np.float64), got {dtype!r}")
        if render_mode not in (None, "rgb_array"):
            raise UserError(f"stlctl.gym: render_mode must be None or 'rgb_array', got {render_mode!r}")
        if (not isinstance(size, tuple | list) or len(size) != 2
                or not all(isinstance(v, int | np.integer) and not isinstance(v, bool) and 16 <= v <= 8192
                           for v in size)):  # (0, 0) was a ZeroDivisionError at the first render
            raise UserError(f"stlctl.gym: size must be (width, height) in pixels, 16 to 8192 each, got {size!r:.60}")
        self.stl_spec, self.robot, self.reward_kind, self.render_mode = spec, robot, reward, render_mode
        # frames come one per control period: RecordVideo and gymnasium's checker read the rate here
        self.metadata = {**self.metadata, "render_fps": 1.0 / float(robot.dt)}
        self.steps = spec.horizon if steps is None else int(steps)
        self.dtype, self.size = np.dtype(dtype), (int(size[0]), int(size[1]))
        self.observation_space = spaces.Box(-np.inf, np.inf, (robot.n_state,), dtype=self.dtype)
        self.action_space = spaces.Box(np.asarray(robot.u_low, self.dtype), np.asarray(robot.u_high, self.dtype),
                                       dtype=self.dtype)
        self._rho = compile_formula(spec.formula, "classical")
        self._rho_safe = compile_formula(spec.safety, "classical") if spec.safety is not None else None
        self.system = robot.make_system()
        self._run_seeds: np.random.Generator | None = None  # seeds of the system's own randomness, one per episode
        self._trace: list[np.ndarray] = []
        self._last = 0.0

    # ------------------------------------------------------------ robustness
    def _held(self) -> torch.Tensor:
        """The trace so far, padded with its last state to ``steps + 1`` samples: ``(1, steps + 1, n)``."""
        xs = np.asarray(self._trace)
        pad = np.repeat(xs[-1:], self.steps + 1 - len(xs), axis=0)
        return torch.as_tensor(np.concatenate([xs, pad]), dtype=torch.float64)[None]

    def robustness(self, which: str = "formula") -> float:
        """Classical robustness of the formula (or of ``safety``) on the held trace so far."""
        rho = self._rho if which == "formula" else self._rho_safe
        if rho is None:
            return float("inf")
        with torch.no_grad():
            return float(rho(self.robot.signals_of(self._held()))[0])

    def _obs(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x, dtype=self.dtype)

    @staticmethod
    def _vector(value: Any, names: tuple[str, ...], what: str) -> np.ndarray:
        """A state or an action from the caller: finite numbers, one per name (flattened)."""
        try:  # a torch policy's action may still require grad: its values (as Controller.act takes a state)
            v = np.asarray(value.detach().cpu() if isinstance(value, torch.Tensor) else value, dtype=np.float64)
        except (TypeError, ValueError, RuntimeError):
            v = None
        if v is None or v.size != len(names) or not np.all(np.isfinite(v)):
            raise UserError(f"stlctl.gym: {what} must have {len(names)} entries ({', '.join(names)}), all finite "
                            f"numbers, got {value!r}")
        return v.reshape(len(names))

    # ------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        if seed is not None or self._run_seeds is None:  # apart from np_random: its x0 draws stay as they were
            self._run_seeds = np.random.default_rng(seed)
        self.system.seed_run(int(self._run_seeds.integers(2**32)))  # a stochastic user system's noise
        if options and "x0" in options:
            x0 = self._vector(options["x0"], self.robot.state_names, "options['x0']")
        else:
            x0 = self.system.sample_initial_state(self.np_random)
        x = np.asarray(self.system.reset(x0), dtype=np.float64)
        check_finite_state(self.system, x, x0, 0, None)  # a diverged simulation is an error, not an observation
        self._trace = [x]
        self._last = self.robustness() if self.reward_kind == "dense" else 0.0
        return self._obs(x), {"t": 0}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        if not self._trace:
            raise EpisodeOrderError("stlctl.gym: call reset() before step()")
        if len(self._trace) > self.steps:
            raise EpisodeOrderError("stlctl.gym: the episode is over; call reset()")
        u = self.system.clip(self._vector(action, self.robot.control_names, "the action"))
        x = np.asarray(self.system.step(u), dtype=np.float64)
        check_finite_state(self.system, x, self._trace[0], len(self._trace), u)
        self._trace.append(x)
        t = len(self._trace) - 1
        done = t == self.steps
        info: dict[str, Any] = {"t": t}
        if self.reward_kind == "dense":
            rho = self.robustness()
            reward, self._last = rho - self._last, rho
        else:
            rho = self.robustness() if done else 0.0
            reward = rho
        if done:
            safe = self.robustness("safety")
            info.update(robustness=rho, satisfied=bool(rho > 0), safety_robustness=safe, unsafe=bool(safe < 0))
        return self._obs(x), float(reward), done, False, info

    def render(self) -> np.ndarray | None:
        """An RGB image ``(H, W, 3)`` of the scene with the spec's regions (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            return None
        import matplotlib.image

        with tempfile.TemporaryDirectory() as tmp:
            try:
                path = self.system.render(Path(tmp) / "frame.png", list(self.stl_spec.all_regions().values()),
                                          *self.size)
            except NotImplementedError as exc:
                raise UserError(f"stlctl.gym: {exc}") from None
            img = matplotlib.image.imread(str(path))
        if img.ndim == 2 or img.shape[-1] < 3:  # a grey PNG (with alpha) from a user's render: (H, W) or (H, W, 2)
            img = np.repeat((img if img.ndim == 2 else img[..., 0])[..., None], 3, axis=-1)
        rgb = img[..., :3]
        return (rgb * 255).round().astype(np.uint8) if rgb.dtype != np.uint8 else rgb

    def close(self) -> None:
        self.system.close()
