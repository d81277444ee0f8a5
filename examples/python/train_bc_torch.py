"""Behaviour cloning with plain PyTorch on tawdi's demonstrations, evaluated in
the Gymnasium environment.

    pip install ./python torch          # torch is not a dependency of tawdi
    python examples/python/train_bc_torch.py [--task reaching|excavation]

The demonstrations come from ``tawdi.rollout`` (the optimal demonstrator,
collected as Alg. 1 collects them, ``a_t^D`` the labels); the policy is an MLP
trained by mean squared error on ``(s_t, a_t^D)``; its test is the task
achievement ``R(τ)`` in ``gymnasium.make("tawdi/<Task>-v0")`` (the return
of an episode). Not run in CI (PyTorch is several GB); see docs/python.md.
"""

from __future__ import annotations

import argparse
import sys

import gymnasium
import numpy as np

import tawdi

try:
    import torch
    from torch import nn
except ImportError:  # pragma: no cover - the example needs PyTorch
    sys.exit("this example needs PyTorch: pip install torch")

ENV_IDS = {"reaching": "tawdi/Reaching-v0", "excavation": "tawdi/Excavation-v0"}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", choices=sorted(ENV_IDS), default="reaching")
    p.add_argument("--episodes", type=int, default=20, help="demonstrations")
    p.add_argument("--epochs", type=int, default=300)
    p.add_argument("--tests", type=int, default=10, help="test episodes")
    args = p.parse_args()
    torch.manual_seed(0)

    demos = tawdi.rollout(args.task, "optimal", seed=0, episodes=args.episodes)
    data = tawdi.stack(demos)
    obs = torch.from_numpy(data["obs"])
    act = torch.from_numpy(data["labels"])
    mean, std = obs.mean(0), obs.std(0).clamp_min(1e-6)
    print(f"{len(demos)} demonstrations, {len(obs)} steps, mean R = {data['achievement'].mean():.4g}")

    model = nn.Sequential(nn.Linear(obs.shape[1], 64), nn.Tanh(), nn.Linear(64, 64), nn.Tanh(), nn.Linear(64, act.shape[1]))
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    for epoch in range(args.epochs):
        perm = torch.randperm(len(obs))
        for i in range(0, len(obs), 256):
            idx = perm[i : i + 256]
            loss = ((model((obs[idx] - mean) / std) - act[idx]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        if epoch % 50 == 0 or epoch == args.epochs - 1:
            print(f"epoch {epoch:4d}  loss {loss.item():.5f}")

    env = gymnasium.make(ENV_IDS[args.task])
    returns = []
    for j in range(args.tests):
        o, _ = env.reset(seed=1000 + j)
        done, ret = False, 0.0
        while not done:
            with torch.no_grad():
                a = model((torch.from_numpy(o) - mean) / std).numpy()
            o, r, terminated, truncated, info = env.step(np.clip(a, env.action_space.low, env.action_space.high))
            ret += r
            done = terminated or truncated
        returns.append(ret)
    print(f"BC (PyTorch): test R = {np.mean(returns):.4g} ± {np.std(returns):.2g} over {args.tests} episodes")
    print(f"the demonstrator: R = {data['achievement'].mean():.4g}")


if __name__ == "__main__":
    main()
