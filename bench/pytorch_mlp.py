#!/usr/bin/env python3
"""PyTorch reference for `cargo bench -p tawdi --bench train`.

Trains the same network (31 -> 64 -> 64 -> 3, tanh or relu, PyTorch's default
nn.Linear initialisation) on the same synthetic data (the xorshift* stream of
core/benches/train.rs) with the same protocol: whitened inputs, batch 256,
Adam (lr 0.01, betas 0.9/0.999, eps 1e-8), weighted MSE
L = (1/B) sum_i w_i ||pi(s_i) - a_i||^2, float32, one thread
(torch.set_num_threads(1)), reshuffled every epoch.

Prints a human-readable report and, as its last line, one JSON object:
  train_samples_per_s   tanh, 12,000 samples, on process CPU time (the headline
                        figure; wall-clock figures are reported beside it)
  train_<act>_<n>       samples/s for tanh/relu and n = 12,000 / 120,000
  inference_us          one state, torch.no_grad()
With --pair, only the headline (tanh, 12,000 samples, 20 epochs) once, and the
JSON line holds train_samples_per_s alone: the Rust bench alternates this with
its own run of the same figure, so that both sides of each ratio are measured
within seconds of each other on a machine whose speed drifts.
Run: python3 bench/pytorch_mlp.py [--quick | --pair]
"""

import json
import math
import statistics
import sys
import time

import numpy as np
import torch

OBS, HIDDEN, ACT, BATCH = 31, (64, 64), 3, 256
MASK = (1 << 64) - 1


def synthetic(n):
    """The data of core/benches/train.rs::synthetic, bit for bit in the inputs."""
    state = 0x9E3779B97F4A7C15
    draws = np.empty(n * (OBS + 1), dtype=np.uint64)
    for k in range(n * (OBS + 1)):
        state ^= state >> 12
        state ^= (state << 25) & MASK
        state ^= state >> 27
        draws[k] = ((state * 0x2545F4914F6CDD1D) & MASK) >> 40
    u = draws.astype(np.float32) * np.float32(2.0 / 16777216.0) - np.float32(1.0)
    u = u.reshape(n, OBS + 1)
    s, w = u[:, :OBS], np.float32(0.5) + np.float32(0.5) * u[:, OBS]
    a = np.stack([np.sin(s[:, o] + s[:, o + 3]) + s[:, o + 6] * s[:, o + 9] for o in range(ACT)], axis=1)
    return s.astype(np.float32), a.astype(np.float32), w.astype(np.float32)


def weighted_whitening(s, w):
    total = w.astype(np.float64).sum()
    mean = (w[:, None] * s).sum(0, dtype=np.float64) / total
    var = (w[:, None] * (s - mean) ** 2).sum(0, dtype=np.float64) / total
    std = np.sqrt(var)
    std[std < 1e-6] = 1.0
    return ((s - mean) / std).astype(np.float32)


def model(activation):
    act = torch.nn.Tanh if activation == "tanh" else torch.nn.ReLU
    return torch.nn.Sequential(
        torch.nn.Linear(OBS, HIDDEN[0]), act(), torch.nn.Linear(HIDDEN[0], HIDDEN[1]), act(), torch.nn.Linear(HIDDEN[1], ACT)
    )


def train_speed(activation, s, a, w, epochs, repeats):
    n = s.shape[0]
    x, y, wt = torch.from_numpy(s), torch.from_numpy(a), torch.from_numpy(w)
    rates, cpu_rates, final = [], [], float("nan")
    for rep in range(repeats):
        torch.manual_seed(rep)
        net = model(activation)
        opt = torch.optim.Adam(net.parameters(), lr=0.01, betas=(0.9, 0.999), eps=1e-8)
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(epochs):
            order = torch.randperm(n)
            total = 0.0
            for start in range(0, n, BATCH):
                idx = order[start : start + BATCH]
                xb, yb, wb = x[idx], y[idx], wt[idx]
                opt.zero_grad(set_to_none=True)
                loss = (wb * ((net(xb) - yb) ** 2).sum(1)).mean()
                loss.backward()
                opt.step()
                total += loss.item() * idx.shape[0]
            final = total / n
        rates.append(n * epochs / (time.perf_counter() - t0))
        cpu_rates.append(n * epochs / (time.process_time() - c0))
    return statistics.median(rates), statistics.median(cpu_rates), final


def inference_us(repeats):
    net = model("tanh")
    x = torch.randn(1, OBS)
    out = []
    with torch.no_grad():
        for _ in range(repeats):
            t0 = time.perf_counter()
            for _ in range(2000):
                net(x)
            out.append((time.perf_counter() - t0) / 2000 * 1e6)
    return statistics.median(out)


def main():
    quick = "--quick" in sys.argv
    torch.set_num_threads(1)
    if "--pair" in sys.argv:
        s, a, w = synthetic(12_000)
        s = weighted_whitening(s, w)
        _, cpu_rate, _ = train_speed("tanh", s, a, w, 20, 1)
        print(json.dumps({"train_samples_per_s": cpu_rate}))
        return
    repeats = 3 if quick else 5
    report = {"torch_version": torch.__version__, "threads": torch.get_num_threads()}
    print(f"torch {torch.__version__}, {torch.get_num_threads()} thread, network {OBS} -> 64 -> 64 -> {ACT}, batch {BATCH}")
    for n, epochs in ((12_000, 20), (120_000, 2)):
        s, a, w = synthetic(n)
        s = weighted_whitening(s, w)
        for activation in ("tanh", "relu"):
            e = max(1, math.ceil(epochs / 2)) if quick else epochs
            rate, cpu_rate, loss = train_speed(activation, s, a, w, e, repeats)
            report[f"train_{activation}_{n}"] = {
                "wall_samples_per_s": rate,
                "cpu_samples_per_s": cpu_rate,
                "final_loss": loss,
            }
            print(
                f"train {activation:4} n = {n:6}: {rate / 1e6:.3f} M samples/s wall, "
                f"{cpu_rate / 1e6:.3f} M samples/s on-CPU; loss {loss:.4f}"
            )
    # The headline, like the Rust bench's: on-CPU time (the machine is shared).
    report["train_samples_per_s"] = report["train_tanh_12000"]["cpu_samples_per_s"]
    report["train_samples_per_s_wall"] = report["train_tanh_12000"]["wall_samples_per_s"]
    report["inference_us"] = inference_us(repeats)
    print(f"inference, one state: {report['inference_us']:.1f} us")
    print(json.dumps(report))


if __name__ == "__main__":
    main()
