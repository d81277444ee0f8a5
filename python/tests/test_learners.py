"""tawdi.run against the CLI, the GIL, policies."""

from __future__ import annotations

import json
import threading

import numpy as np
import pytest

import tawdi

from conftest import rust_program

# A tiny protocol, the same for the CLI and tawdi.run.
PROTOCOL = dict(iterations=3, epochs=5, tests_per_iteration=2)
METHODS = ["TAW-DI", "DAgger"]
SEED = 3


def mean(xs):
    # The core's `summarize`: finite values summed left to right.
    s, n = -0.0, 0
    for x in xs:
        if np.isfinite(x):
            s += x
            n += 1
    return s / n


@pytest.fixture(scope="module")
def cli_results(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    rust_program(
        "tawdi-cli", "tawdi", "reproduce", "--task", "reaching",
        "--methods", ",".join(METHODS), "--seeds", "1", "--first-seed", str(SEED),
        "--iterations", str(PROTOCOL["iterations"]), "--epochs", str(PROTOCOL["epochs"]),
        "--tests", str(PROTOCOL["tests_per_iteration"]), "--threads", "1", "--quiet", "--out", str(out),
    )
    return json.loads((out / "results.json").read_text())


@pytest.mark.parametrize("method", METHODS)
def test_a_run_equals_the_clis_results_for_the_same_protocol(cli_results, method):
    r = tawdi.run("reaching", method, seed=SEED, **PROTOCOL)
    m = cli_results["methods"][method]
    its = r["iterations"]
    assert len(its) == PROTOCOL["iterations"]
    assert r["config"] == cli_results["config"]
    # One seed: the CLI's per-seed series are this run's numbers, bit for bit.
    assert m["achievement_by_seed"] == [[mean(it["test_achievements"]) for it in its]]
    assert m["achievement"]["mean"] == [mean(it["test_achievements"]) for it in its]
    traces = [it["sigma_trace"] for it in its]
    assert m["disturbance_trace"]["mean"] == traces
    assert m["samples"]["mean"] == [float(it["num_samples"]) for it in its]
    assert m["effective_trajectories"]["mean"] == [it["effective_trajectories"] for it in its]
    assert m["final_train_loss"]["mean"] == [it["train_losses"][-1] for it in its]
    np.testing.assert_array_equal(r["sigma_trace"], traces)
    np.testing.assert_array_equal(np.trace(r["sigma"], axis1=1, axis2=2), r["sigma_trace"])
    if method == "TAW-DI":
        assert traces[0] == 0.0 and traces[-1] > 0.0, "Σ_0 = 0, then a disturbance is injected"
    assert r["achievements"].shape == (PROTOCOL["iterations"], PROTOCOL["tests_per_iteration"])
    assert [len(w) for w in r["weights"]] == [2, 4, 6]


def test_another_seed_gives_another_run(cli_results):
    r = tawdi.run("reaching", "TAW-DI", seed=SEED + 1, **PROTOCOL)
    m = cli_results["methods"]["TAW-DI"]
    assert m["achievement_by_seed"][0] != [mean(it["test_achievements"]) for it in r["iterations"]]


def test_the_gil_is_released_while_a_run_goes_on():
    # With a huge switch interval a thread holding the GIL keeps it: the main
    # thread gets to run while the run is going on only if the run released it.
    import sys

    old = sys.getswitchinterval()
    state = {"done": False}
    started = threading.Event()

    def work():
        started.set()
        tawdi.run("reaching", "BC°", seed=0, iterations=2, epochs=2000)
        state["done"] = True

    sys.setswitchinterval(60.0)
    try:
        t = threading.Thread(target=work)
        t.start()
        started.wait()
        seen_running = not state["done"]
        t.join()
    finally:
        sys.setswitchinterval(old)
    assert seen_running and state["done"]


def test_the_trained_policy_acts_on_batches_and_survives_its_file(tmp_path):
    r = tawdi.run("reaching", "BC°", seed=0, iterations=1, epochs=5)
    policy = r["policy"]
    obs = np.stack([t.obs[0] for t in r["last_tests"]])
    batch = policy(obs)
    assert batch.shape == (len(obs), 2) and batch.dtype == np.float32
    for row, o in zip(batch, obs):
        np.testing.assert_array_equal(row, policy(o))
    path = tmp_path / "policy.safetensors"
    tawdi.save_policy(path, policy)
    again = tawdi.load_policy(path)
    np.testing.assert_array_equal(again(obs), batch)
    assert again.to_bytes() == policy.to_bytes()
    assert json.loads(again.config)["epochs"] == 5
    # The policy's tests: its own actions were executed (rollout "learner").
    tau = r["last_tests"][0]
    assert tau.rollout == "learner"
    np.testing.assert_array_equal(policy(tau.obs), tau.executed)
