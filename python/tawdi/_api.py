"""The learners, the demonstrators' rollouts and the project's file formats."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Union

import numpy as np

from . import _tawdi
from ._tawdi import Policy, Trajectory

PathLike = Union[str, "os.PathLike[str]"]

# IterationRecord's fields that hold numbers written losslessly
# (numbers, or "NaN"/"inf"/"-inf"): vectors and scalars.
_VECTORS = ("collected_achievements", "policy_weights", "train_losses", "test_achievements")
_SCALARS = ("sigma_trace", "effective_trajectories", "next_sigma_trace")


def _num(x: Any) -> float:
    """A lossless JSON number: a number, "NaN", "inf", "-inf" or null (NaN)."""
    return float("nan") if x is None else float(x)


def _iteration(rec: Dict[str, Any]) -> Dict[str, Any]:
    out = dict(rec)
    out["sigma"] = np.array([[_num(v) for v in row] for row in rec["sigma"]], dtype=np.float64)
    for k in _VECTORS:
        out[k] = np.array([_num(v) for v in rec[k]], dtype=np.float64)
    for k in _SCALARS:
        out[k] = _num(rec[k])
    out["test_metrics"] = {
        name: np.array([_num(v) for v in values], dtype=np.float64)
        for name, values in rec.get("test_metrics", {}).items()
    }
    out["next_sigma_held_out"] = bool(rec.get("next_sigma_held_out", False))
    return out


def run(task: str, method: str, seed: int = 0, **protocol: Any) -> Dict[str, Any]:
    """Alg. 1 for one method on one seed: the run ``tawdi reproduce`` makes.

    ``task`` is ``"reaching"`` or ``"excavation"``; ``method`` one of
    :func:`tawdi.method_names` (``"TAW-DI"``, ``"DART*"``, ``"BC°"``/``"BCo"``, …).
    The protocol keywords are the flags of ``tawdi reproduce`` (the parameter
    registry's keys, with the same domains):
    ``quick`` (K = 4, 30 epochs), ``iterations`` (K), ``episodes`` (E; also
    ``episodes_per_iteration``), ``tests`` (also ``tests_per_iteration``), ``epochs``,
    ``temperature`` (β of ``w ∝ exp(R/β)``), ``disturbance_scale`` (α on Σ̂),
    ``demonstration_noise`` (σ, m) and ``sigma_estimate`` (``"held-out"`` or
    ``"in-sample"``); the task's defaults otherwise. The GIL is released
    while the run goes on (an excavation run takes minutes).

    Returns the run's record as plain Python and NumPy, every number the
    Rust run's bit for bit:

    - ``iterations``: one dict per iteration k with ``sigma`` (Σ_k, ``(d, d)``),
      ``sigma_trace`` (tr Σ_k), ``collected_achievements`` (R of τ_k^e),
      ``policy_weights`` (the weights w(τ) of every trajectory so far used
      by the policy update), ``effective_trajectories``, ``num_samples``,
      ``num_trajectories``, ``train_losses``, ``test_achievements`` (R of the
      tests of π^k), ``test_metrics``, ``next_sigma_trace`` (tr Σ_{k+1}) and
      ``next_sigma_held_out``;
    - ``achievements``: ``(K, tests)``, the test achievements per iteration;
    - ``sigma``: ``(K, d, d)``, Σ_k per iteration; ``sigma_trace``: ``(K,)``;
    - ``weights``: the ``policy_weights`` of each iteration (growing lengths);
    - ``policy``: the final :class:`Policy` π_θ (``None`` if never trained);
    - ``dataset``: every collected :class:`Trajectory`; ``last_tests``: the
      last iteration's test episodes;
    - ``task``, ``method``, ``seed``, ``config`` (the full configuration as a
      dict) and ``demonstration_noise``.

    Raises :class:`tawdi.TawdiError` with the Rust message on an unknown
    task, method or keyword, or a value out of range.
    """
    raw = _tawdi.run(task, method, seed, **protocol)
    iterations = [_iteration(r) for r in json.loads(raw["iterations"])]
    tests = max((len(it["test_achievements"]) for it in iterations), default=0)
    achievements = np.full((len(iterations), tests), np.nan)
    for k, it in enumerate(iterations):
        achievements[k, : len(it["test_achievements"])] = it["test_achievements"]
    dim = iterations[0]["sigma"].shape[0] if iterations else 0
    return {
        "task": raw["task"],
        "method": raw["method"],
        "seed": raw["seed"],
        "config": json.loads(raw["config"]),
        "demonstration_noise": raw["demonstration_noise"],
        "iterations": iterations,
        "achievements": achievements,
        "sigma": np.array([it["sigma"] for it in iterations]).reshape(len(iterations), dim, dim),
        "sigma_trace": np.array([it["sigma_trace"] for it in iterations], dtype=np.float64),
        "weights": [it["policy_weights"] for it in iterations],
        "policy": raw["policy"],
        "dataset": raw["dataset"],
        "last_tests": raw["last_tests"],
    }


def rollout(
    task: str,
    demonstrator: str = "optimal",
    seed: int = 0,
    episodes: int = 1,
    sigma: Optional[Any] = None,
    demonstration_noise: Optional[float] = None,
) -> List[Trajectory]:
    """Demonstrations by ``demonstrator`` (``"optimal"`` or ``"sub_optimal"``).

    Episode ``e`` is collected as Alg. 1 collects episode ``e`` of its first
    iteration on ``seed``: the demonstrator acts, ``N(0, Σ)`` is added
    (``sigma``: a ``(d, d)`` covariance, checked; none when ``None``), its
    clean action ``a_t^D`` is the label. Each :class:`Trajectory` has its
    arrays as NumPy (``obs``, ``labels``, ``executed``) and ``R(τ)``
    (``achievement``); :func:`stack` joins them for another library.
    """
    return _tawdi.rollout(task, demonstrator, seed, episodes, sigma, demonstration_noise)


def stack(trajectories: Sequence[Trajectory]) -> Dict[str, np.ndarray]:
    """The trajectories' steps in one set of arrays, for other libraries.

    ``obs`` ``(N, obs_dim)`` (s_t), ``labels`` ``(N, action_dim)`` (a_t^D, the
    expert's actions), ``executed`` (what was commanded), ``episode`` ``(N,)``
    (the index of each step's trajectory in ``trajectories``), ``dones``
    ``(N,)`` (True on each trajectory's last step) and ``achievement``
    ``(len(trajectories),)`` (R(τ)).
    """
    if not trajectories:
        raise _tawdi.TawdiError("stack() needs at least one trajectory")
    obs = [t.obs for t in trajectories]
    dones = []
    for t in trajectories:
        d = np.zeros(len(t), dtype=bool)
        if len(t):
            d[-1] = True
        dones.append(d)
    return {
        "obs": np.concatenate(obs),
        "labels": np.concatenate([t.labels for t in trajectories]),
        "executed": np.concatenate([t.executed for t in trajectories]),
        "episode": np.concatenate([np.full(len(t), i, dtype=np.int64) for i, t in enumerate(trajectories)]),
        "dones": np.concatenate(dones),
        "achievement": np.array([t.achievement for t in trajectories], dtype=np.float64),
    }


def _write_atomic(path: PathLike, data: bytes) -> None:
    """Write ``data`` to a temporary file beside ``path``, then rename it over
    ``path``: a crash leaves the old file or the new one, never a torn one."""
    target = Path(path)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.tmp-")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def save_trajectories(path: PathLike, trajectories: Sequence[Trajectory]) -> None:
    """Write trajectories as JSON Lines (docs/formats.md), atomically."""
    _write_atomic(path, _tawdi.trajectories_to_jsonl(list(trajectories)).encode("utf-8"))


def load_trajectories(path: PathLike) -> List[Trajectory]:
    """Read a JSON Lines trajectory file strictly (a malformed line, a wrong
    dimension or a missing end line raises :class:`tawdi.TawdiError` naming
    the line)."""
    return _tawdi.trajectories_from_jsonl(Path(path).read_bytes())


def save_policy(path: PathLike, policy: Policy) -> None:
    """Write a policy as safetensors (docs/formats.md; PyTorch reads it), atomically."""
    _write_atomic(path, policy.to_bytes())


def load_policy(path: PathLike) -> Policy:
    """Read a safetensors policy written by tawdi (``tawdi train``, :func:`save_policy`)."""
    return Policy.from_bytes(Path(path).read_bytes())
