"""Shared helpers of the pytest suite: values produced by the Rust side.

The suite compares the Python package with what Rust prints itself (the
`task_resets` example, the `tawdi` CLI), so nothing here is a number typed in.
`cargo xtask test` runs it with `CARGO` and `CARGO_TARGET_DIR` set; run alone,
`cargo` on `PATH` builds what it needs.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path
from typing import List

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


def cargo(*args: str) -> str:
    """`cargo <args>` in the workspace; its standard output."""
    exe = os.environ.get("CARGO", "cargo")
    out = subprocess.run([exe, *args], cwd=ROOT, capture_output=True, text=True, timeout=1800)
    if out.returncode != 0:
        raise AssertionError(f"cargo {' '.join(args)} failed:\n{out.stderr[-4000:]}")
    return out.stdout


def rust_resets(task: str, seeds: List[int]) -> dict:
    """The Rust task's `reset(seed)` then `observe`, per seed, exactly (f32 bits)."""
    text = cargo("run", "-q", "-p", "tawdi-python", "--example", "task_resets", "--", task, *map(str, seeds))
    out = {}
    for line in text.splitlines():
        seed, *bits = line.split()
        out[int(seed)] = np.array([int(b, 16) for b in bits], dtype=np.uint32).view(np.float32)
    return out


@pytest.fixture(scope="session")
def reaching_resets() -> dict:
    return rust_resets("reaching", [0, 1, 42, 2**64 - 1])


@pytest.fixture(scope="session")
def excavation_resets() -> dict:
    return rust_resets("excavation", [0, 5])
