"""tawdi for Python: Task-Achievement-Weighted Disturbance Injection (TAW-DI).

The tasks of the paper as Gymnasium environments (:mod:`tawdi.envs`,
``gymnasium.make("tawdi/Reaching-v0")`` and ``"tawdi/Excavation-v0"``), their
demonstrators ``π_{θ^D}`` as experts, and the learners of Alg. 1 — BC*, BC°,
DART*, DART°, TAW-BC, TAW-DI and DAgger — over NumPy, all running the Rust
core (``tawdi._tawdi``): the same numbers as ``tawdi reproduce``, bit for bit.

Symbols of the paper used in the docstrings:

- ``s_t``, ``a_t``: observation and action; ``a_t^D`` the demonstrator's action.
- ``R(τ)``: the task achievement of an episode τ (higher is better; the
  cost is ``c(τ) = −R(τ)``).
- ``Σ_k``: the covariance of the injected disturbance ``N(0, Σ_k)`` in
  iteration ``k``, Eq. (rw_dart_disturbance).
- ``w(τ) ∝ exp(R(τ)/β)``: the trajectory weights of TAW-DI,
  Eq. (distribution_optimality_variable); β the temperature.
- ``π_θ``: the learned policy, trained by weighted behaviour cloning,
  Eq. (rw_dart_policy).

Errors are :class:`TawdiError` (a ``ValueError``) with the Rust message.
See docs/python.md.
"""

from __future__ import annotations

from . import _tawdi
from ._tawdi import (
    Demonstrator,
    Policy,
    Task,
    TawdiError,
    Trajectory,
    method_names,
    task_info,
    task_names,
)
from ._api import (
    load_policy,
    load_trajectories,
    rollout,
    run,
    save_policy,
    save_trajectories,
    stack,
)
from . import envs

__version__: str = _tawdi.__version__

__all__ = [
    "Demonstrator",
    "Policy",
    "Task",
    "TawdiError",
    "Trajectory",
    "envs",
    "load_policy",
    "load_trajectories",
    "method_names",
    "rollout",
    "run",
    "save_policy",
    "save_trajectories",
    "stack",
    "task_info",
    "task_names",
]
