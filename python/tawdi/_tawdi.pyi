"""Type stubs of the extension module ``tawdi._tawdi`` (the Rust core's bindings).

Symbols of the paper: ``s_t`` observation, ``a_t`` action, ``a_t^D`` the
demonstrator's action, ``R(τ)`` the task achievement, ``Σ`` the covariance of
the injected disturbance ``N(0, Σ)``, ``π_θ`` the learned policy.
"""

from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

ArrayLike = npt.ArrayLike
F32 = npt.NDArray[np.float32]

class TawdiError(ValueError):
    """Input tawdi refuses (a bad seed, a NaN action, a wrong shape, a
    malformed file, an unknown name), with the Rust message."""

class Task:
    """A task of the registry with its demonstrators (reaching, excavation)."""

    def __init__(self, name: str, demonstration_noise: Optional[float] = None) -> None:
        """``demonstration_noise``: σ (m) of the demonstrators' ``U(−σ, σ)`` plan
        noise; ``None``: the task's default (0.1 reaching, 0.3 excavation)."""
    @property
    def name(self) -> str: ...
    @property
    def obs_dim(self) -> int:
        """Dimension of ``s_t``."""
    @property
    def action_dim(self) -> int:
        """Dimension of ``a_t``."""
    @property
    def horizon(self) -> int:
        """Steps ``T`` of an episode."""
    @property
    def dt(self) -> float:
        """Control period (s)."""
    @property
    def actuator_names(self) -> List[str]: ...
    @property
    def t(self) -> int:
        """Steps since the reset."""
    @property
    def done(self) -> bool: ...
    def observation_bounds(self) -> Tuple[F32, F32]:
        """``(low, high)`` of ``s_t`` that the task guarantees."""
    def action_bounds(self) -> Tuple[F32, F32]:
        """``(−v_max, v_max)``: the actuator limits the task clamps ``a_t`` to."""
    def reset(self, seed: int) -> F32:
        """The Rust task's ``reset(seed)``; returns ``s_0``."""
    def observe(self) -> F32:
        """``s_t``."""
    def step(self, action: ArrayLike) -> Tuple[F32, bool, bool]:
        """Apply ``a_t``; returns ``(s_{t+1}, terminated, truncated)``."""
    def achievement(self) -> float:
        """``R(τ)`` of the episode so far."""
    def metrics(self) -> Dict[str, float]:
        """``achievement`` and the task's measurements (``moved_soil_kg``,
        ``deepest_cut_m``, ``depth_violation`` for the excavation)."""
    def demonstrator_names(self) -> List[str]: ...
    def demonstrator(self, name: str) -> "Demonstrator":
        """The demonstrator ``π_{θ^D}`` called ``name``, reset with this task."""
    def render(self, width: int = 640, height: int = 480) -> npt.NDArray[np.uint8]:
        """The app's scene, ``(height, width, 3)`` RGB."""

class Demonstrator:
    """A demonstrator ``π_{θ^D}``: a feedback policy that labels any state."""

    @property
    def name(self) -> str: ...
    def act(self, obs: ArrayLike) -> F32:
        """``a^D`` for the observation ``s``."""
    def reset(self, seed: int, obs: ArrayLike) -> None:
        """Start an episode at ``obs``, drawing the episode's plan noise from ``seed``."""

class Policy:
    """A trained policy ``π_θ(s)``, the MLP of Eq. (rw_dart_policy)."""

    @staticmethod
    def from_bytes(data: bytes) -> "Policy":
        """A policy from safetensors bytes (docs/formats.md)."""
    def to_bytes(self) -> bytes:
        """The policy as safetensors bytes (PyTorch and ``safetensors`` read them)."""
    @property
    def obs_dim(self) -> int: ...
    @property
    def action_dim(self) -> int: ...
    @property
    def num_parameters(self) -> int: ...
    @property
    def config(self) -> str:
        """The ``PolicyConfig`` as JSON (hidden sizes, activation, training)."""
    def __call__(self, obs: ArrayLike) -> F32:
        """``π_θ(s)``: ``(obs_dim,)`` → ``(action_dim,)``, ``(n, obs_dim)`` → ``(n, action_dim)``."""

class Trajectory:
    """One episode τ: ``s_t``, the labels ``a_t^D``, the executed ``a_t^D + ε_t``, ``R(τ)``."""

    @staticmethod
    def from_arrays(
        task: str,
        obs: ArrayLike,
        labels: ArrayLike,
        executed: ArrayLike,
        achievement: float,
        demonstrator: str = "external",
        rollout: str = "demonstrator",
        flags: Optional[Sequence[int]] = None,
        seed: Optional[int] = None,
        sigma: Optional[ArrayLike] = None,
    ) -> "Trajectory":
        """A trajectory from ``(T, obs_dim)`` and ``(T, action_dim)`` arrays, checked."""
    @property
    def task(self) -> str: ...
    @property
    def demonstrator(self) -> str: ...
    @property
    def rollout(self) -> str:
        """``"demonstrator"`` (the demonstrator acted) or ``"learner"`` (the policy did)."""
    @property
    def iteration(self) -> int: ...
    @property
    def episode(self) -> int: ...
    @property
    def seed(self) -> int: ...
    @property
    def obs(self) -> F32:
        """``(T, obs_dim)``: ``s_t``."""
    @property
    def labels(self) -> F32:
        """``(T, action_dim)``: ``a_t^D``."""
    @property
    def executed(self) -> F32:
        """``(T, action_dim)``: the commanded actions."""
    @property
    def flags(self) -> npt.NDArray[np.uint32]: ...
    @property
    def sigma(self) -> npt.NDArray[np.float64]:
        """Σ in force during the episode, ``(d, d)``."""
    @property
    def achievement(self) -> float:
        """``R(τ)``."""
    @property
    def metrics(self) -> Dict[str, float]: ...
    def __len__(self) -> int: ...

def trajectories_to_jsonl(trajectories: List[Trajectory]) -> str: ...
def trajectories_from_jsonl(data: bytes) -> List[Trajectory]: ...
def rollout(
    task: str,
    demonstrator: str = "optimal",
    seed: Optional[int] = None,
    episodes: int = 1,
    sigma: Optional[ArrayLike] = None,
    demonstration_noise: Optional[float] = None,
) -> List[Trajectory]: ...
def run(task: str, method: str, seed: int, **protocol: Any) -> Dict[str, Any]: ...
def task_info(name: str) -> Dict[str, Any]: ...
def task_names() -> List[str]: ...
def method_names() -> List[str]: ...
