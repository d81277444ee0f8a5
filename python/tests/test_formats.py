"""Rollouts as NumPy arrays and the project's trajectory format."""

from __future__ import annotations

import json

import numpy as np

import tawdi


def test_rollout_arrays_round_trip_through_the_trajectory_format(tmp_path):
    taus = tawdi.rollout("reaching", "sub_optimal", seed=4, episodes=3, sigma=0.01 * np.eye(2))
    path = tmp_path / "demos.jsonl"
    tawdi.save_trajectories(path, taus)
    back = tawdi.load_trajectories(path)
    assert back == taus
    for a, b in zip(taus, back):
        for field in ("obs", "labels", "executed", "flags", "sigma"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
        assert a.achievement == b.achievement and a.seed == b.seed and a.demonstrator == b.demonstrator
    # Disturbed: what was executed is not the label.
    assert not np.array_equal(taus[0].executed, taus[0].labels)
    np.testing.assert_array_equal(taus[0].sigma, 0.01 * np.eye(2))


def test_arrays_from_another_library_are_written_in_the_format_and_read_back(tmp_path):
    src = tawdi.rollout("excavation", "optimal", seed=1, episodes=1)[0]
    made = tawdi.Trajectory.from_arrays(
        "excavation", src.obs.astype(np.float64), src.labels, src.executed, src.achievement,
        demonstrator="optimal", seed=src.seed,
    )
    path = tmp_path / "made.jsonl"
    tawdi.save_trajectories(path, [made])
    (again,) = tawdi.load_trajectories(path)
    np.testing.assert_array_equal(again.obs, src.obs)
    np.testing.assert_array_equal(again.labels, src.labels)
    assert again.achievement == src.achievement
    # The file is the documented JSON Lines: a header, T steps, an end line.
    lines = [json.loads(l) for l in path.read_text().splitlines()]
    assert [l["kind"] for l in (lines[0], lines[1], lines[-1])] == ["episode", "step", "end"]
    assert len(lines) == len(src) + 2 and lines[0]["obs_dim"] == 31


def test_stack_joins_the_steps_for_other_libraries():
    taus = tawdi.rollout("reaching", "optimal", seed=0, episodes=2)
    s = tawdi.stack(taus)
    n = sum(len(t) for t in taus)
    assert s["obs"].shape == (n, 2) and s["labels"].shape == (n, 2)
    assert s["dones"].sum() == 2 and s["dones"][len(taus[0]) - 1]
    np.testing.assert_array_equal(s["episode"][: len(taus[0])], 0)
    np.testing.assert_array_equal(s["achievement"], [t.achievement for t in taus])


def test_a_rollout_is_the_demonstration_alg1_collects():
    # The dataset of a run's first iteration holds the same episodes the
    # rollout helper makes for that seed (episode e by demonstrator e mod 2).
    r = tawdi.run("reaching", "BC°", seed=6, iterations=1, epochs=1)
    first = [t for t in r["dataset"] if t.iteration == 0]
    opt = tawdi.rollout("reaching", "optimal", seed=6, episodes=2)
    sub = tawdi.rollout("reaching", "sub_optimal", seed=6, episodes=2)
    np.testing.assert_array_equal(first[0].obs, opt[0].obs)
    np.testing.assert_array_equal(first[1].obs, sub[1].obs)
    assert first[1].achievement == sub[1].achievement
