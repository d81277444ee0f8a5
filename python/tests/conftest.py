"""Shared helpers of the pytest suite: values produced by the Rust side.

The suite compares the Python package with what Rust prints itself (the
`task_resets` example, the `tawdi` CLI), so nothing here is a number typed in.
`cargo xtask test` runs it with `TAWDI_RUST_BIN_DIR` set to the folder where
`cargo test --workspace` put those programs (`<target>/debug`), so they are
not built again with another feature resolution; run alone, `cargo run`
builds what it needs.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path
from typing import List

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


def rust_program(package: str, program: str, *args: str, example: bool = False) -> str:
    """The standard output of the workspace's `program` (a binary of `package`,
    or its example) run with `args`."""
    built = os.environ.get("TAWDI_RUST_BIN_DIR")
    if built:
        cmd = [str(Path(built) / ("examples" if example else "") / program), *args]
    else:
        kind = "--example" if example else "--bin"
        cmd = [os.environ.get("CARGO", "cargo"), "run", "-q", "-p", package, kind, program, "--", *args]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=1800)
    if out.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} failed:\n{out.stderr[-4000:]}")
    return out.stdout


def rust_resets(task: str, seeds: List[int]) -> dict:
    """The Rust task's `reset(seed)` then `observe`, per seed, exactly (f32 bits)."""
    text = rust_program("tawdi-python", "task_resets", task, *map(str, seeds), example=True)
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
