"""The paper's tasks as Gymnasium environments.

``import tawdi`` registers them::

    env = gymnasium.make("tawdi/Reaching-v0")            # s = (x, y), a = (v_x, v_y)
    env = gymnasium.make("tawdi/Excavation-v0", render_mode="rgb_array")

Both step the Rust task itself (``tawdi._tawdi.Task``): ``reset(seed=s)`` is
the Rust task's ``reset(s)``, so the initial state ``s_0`` is the one Alg. 1
sees for that seed. Spaces are ``Box`` (float32) from the task's own
bounds: the actuator limits ``|a_i| ≤ v_max,i`` for actions (the task clamps
to them) and what the task guarantees for observations.

Reward: the task achievement ``R(τ)`` is a property of the whole episode
(the paper's cost ``c(τ) = −R(τ)``), so the reward is 0 on every step but
the last, and ``R(τ)`` on the last (``truncated`` at the horizon ``T``): the
return of an episode is ``R(τ)`` (docs/decisions.md). ``info`` carries the
task's measurements on every step and after ``reset``: ``achievement``
(``R`` so far), ``t`` and, for the excavation, ``moved_soil_kg`` (the dump
bin's scale), ``deepest_cut_m`` (``d_max``) and ``depth_violation``
(``d_max > 1.5 m``).
"""

from __future__ import annotations

from typing import Any, ClassVar, Dict, List, Optional, Tuple

import gymnasium
import numpy as np
from gymnasium import spaces

from . import _tawdi

__all__ = ["TawdiEnv", "ReachingEnv", "ExcavationEnv", "IDS"]

#: The registered environment ids, by task name.
IDS: Dict[str, str] = {"reaching": "tawdi/Reaching-v0", "excavation": "tawdi/Excavation-v0"}

_SEED_SPACE = 2**63


class TawdiEnv(gymnasium.Env):
    """A task of tawdi's registry as a ``gymnasium.Env`` (subclassed per task)."""

    task_name: ClassVar[str]
    metadata: Dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        render_mode: Optional[str] = None,
        demonstration_noise: Optional[float] = None,
        width: int = 640,
        height: int = 480,
    ) -> None:
        """``demonstration_noise``: σ (m) of the demonstrators' ``U(−σ, σ)``
        plan noise (``None``: the task's default); ``width`` × ``height``: the
        image size of ``render()``."""
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise _tawdi.TawdiError(
                f"render_mode {render_mode!r} is not supported (supported: 'rgb_array' or None)"
            )
        self.render_mode = render_mode
        self._task = _tawdi.Task(self.task_name, demonstration_noise)
        self._size = (int(width), int(height))
        low, high = self._task.observation_bounds()
        self.observation_space = spaces.Box(low=low, high=high, dtype=np.float32)
        alow, ahigh = self._task.action_bounds()
        self.action_space = spaces.Box(low=alow, high=ahigh, dtype=np.float32)
        self._seed: Optional[int] = None

    @property
    def task(self) -> _tawdi.Task:
        """The Rust task under this environment."""
        return self._task

    @property
    def seed_used(self) -> Optional[int]:
        """The seed of the current episode's ``reset`` (the Rust task's seed)."""
        return self._seed

    def _info(self) -> Dict[str, Any]:
        info: Dict[str, Any] = dict(self._task.metrics())
        info["t"] = self._task.t
        return info

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[np.ndarray, Dict[str, Any]]:
        """Start an episode: the Rust task's ``reset(seed)``; without a seed,
        the next seed is drawn from ``self.np_random`` (seeded by the last
        seed given). The demonstrators handed out by :meth:`demonstrator`
        are reset too. ``options`` are not used (a non-empty dict raises)."""
        if options:
            raise _tawdi.TawdiError(f"reset() takes no options, got {sorted(options)}")
        if seed is not None:
            obs = self._task.reset(seed)  # checks the seed first: the Rust message
            super().reset(seed=seed)
            task_seed = seed
        else:
            super().reset(seed=None)
            task_seed = int(self.np_random.integers(0, _SEED_SPACE))
            obs = self._task.reset(task_seed)
        self._seed = int(task_seed)
        return obs, self._info()

    def step(self, action: Any) -> Tuple[np.ndarray, float, bool, bool, Dict[str, Any]]:
        """Apply ``a_t`` for one control period ``dt``. A wrong shape or a
        NaN raises :class:`tawdi.TawdiError`; values beyond the limits are
        clamped by the task. The reward is ``R(τ)`` on the last step, else 0."""
        obs, terminated, truncated = self._task.step(action)
        reward = float(self._task.achievement()) if (terminated or truncated) else 0.0
        return obs, reward, bool(terminated), bool(truncated), self._info()

    def render(self) -> Optional[np.ndarray]:
        """The app's scene as an ``(height, width, 3)`` uint8 image with
        ``render_mode="rgb_array"``; ``None`` otherwise."""
        if self.render_mode != "rgb_array":
            return None
        w, h = self._size
        return self._task.render(w, h)

    def demonstrator(self, name: str = "optimal") -> _tawdi.Demonstrator:
        """The demonstrator ``π_{θ^D}`` called ``name`` (``"optimal"``,
        ``"sub_optimal"``) as an expert: ``act(obs)`` is ``a^D`` for any
        observation. It is reset with every ``reset`` of this environment
        (its own seed derived from the task's)."""
        return self._task.demonstrator(name)

    def demonstrator_names(self) -> List[str]:
        """The task's demonstrators."""
        return self._task.demonstrator_names()


class ReachingEnv(TawdiEnv):
    """The 2-D reaching task of the paper's Fig. 1: a point ``s = (x, y)``
    velocity-controlled (``a = (v_x, v_y)``, ``|a_i| ≤ 1`` m/s) towards
    ``G = (1, 0)`` on a laterally unstable plant; ``R(τ) = −‖p_T − G‖`` (m);
    ``T = 60`` steps of 0.05 s."""

    task_name = "reaching"
    metadata = {"render_modes": ["rgb_array"], "render_fps": round(1 / _tawdi.task_info("reaching")["dt"])}


class ExcavationEnv(TawdiEnv):
    """The paper's soil stripping with a 2-D excavator on granular soil:
    ``s = (q, q̇, h)`` (31-D: 3 joint angles, 3 joint velocities, 25 soil
    heights), ``a`` the joint velocity commands (rad/s), ``R(τ)`` the soil
    mass in the dump bin (kg); ``T = 600`` steps of 0.1 s."""

    task_name = "excavation"
    metadata = {"render_modes": ["rgb_array"], "render_fps": round(1 / _tawdi.task_info("excavation")["dt"])}


def _register() -> None:
    for task, cls in (("reaching", ReachingEnv), ("excavation", ExcavationEnv)):
        env_id = IDS[task]
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point=f"{__name__}:{cls.__name__}",
                max_episode_steps=_tawdi.task_info(task)["horizon"],
            )


_register()
