"""Bad input raises tawdi.TawdiError (a ValueError) with the Rust message."""

from __future__ import annotations

import numpy as np
import pytest

import tawdi
from tawdi.envs import ReachingEnv


def test_a_nan_action_or_a_wrong_shape_raises_and_leaves_the_episode_as_it_was():
    env = ReachingEnv()
    obs, _ = env.reset(seed=1)
    with pytest.raises(tawdi.TawdiError, match=r"action\[1\] = NaN is not a finite number"):
        env.step(np.array([0.0, np.nan]))
    with pytest.raises(tawdi.TawdiError, match=r"action has shape \[3\], expected \(2,\)"):
        env.step([0.0, 0.0, 0.0])
    with pytest.raises(tawdi.TawdiError, match=r"action has shape \[1, 2\], expected \(2,\)"):
        env.step([[0.0, 0.0]])
    assert env.task.t == 0
    np.testing.assert_array_equal(env.task.observe(), obs)
    assert issubclass(tawdi.TawdiError, ValueError)


@pytest.mark.parametrize("seed", [-1, 2**64, 1.5, "3", True])
def test_a_bad_seed_raises_with_the_range(seed):
    with pytest.raises(tawdi.TawdiError, match=r"is not an integer in 0\.\.=18446744073709551615"):
        ReachingEnv().reset(seed=seed)
    with pytest.raises(tawdi.TawdiError, match=r"is not an integer in 0\.\.="):
        tawdi.run("reaching", "TAW-DI", seed=seed, iterations=1)


def test_unknown_names_list_the_known_ones():
    with pytest.raises(tawdi.TawdiError, match=r'unknown task "digging" \(known: reaching, excavation\)'):
        tawdi.Task("digging")
    with pytest.raises(tawdi.TawdiError, match=r'unknown method "TAW"'):
        tawdi.run("reaching", "TAW")
    with pytest.raises(tawdi.TawdiError, match=r'has no demonstrator "expert" \(known: optimal, sub_optimal\)'):
        ReachingEnv().demonstrator("expert")
    with pytest.raises(tawdi.TawdiError, match=r'unknown protocol keyword "iteration"'):
        tawdi.run("reaching", "TAW-DI", iteration=2)


@pytest.mark.parametrize(
    "kw,message",
    [
        (dict(iterations=0), r"iterations: 0 is out of range: at least 1 \(range \[1, 1000\]\)"),
        (dict(epochs=2.5), r"epochs must be an integer in \[1, 100000\]"),
        (dict(temperature=float("nan")), r"temperature: NaN is not a finite number"),
        (dict(temperature=-1), r"temperature: -1 is out of range: must be greater than 0"),
        (dict(disturbance_scale=float("inf")), r"disturbance_scale: inf is not a finite number"),
        (dict(demonstration_noise=-0.1), r"demonstration_noise: -0.1 is out of range: must be at least 0 m"),
        (dict(sigma_estimate="median"), r'"median" is not a Σ estimate'),
    ],
)
def test_protocol_values_out_of_their_domain_raise(kw, message):
    with pytest.raises(tawdi.TawdiError, match=message):
        tawdi.run("reaching", "TAW-DI", seed=0, **kw)


def test_a_step_outside_an_episode_raises():
    env = ReachingEnv()
    with pytest.raises(tawdi.TawdiError, match=r"step\(\) before the first reset\(\)"):
        env.step([0.0, 0.0])
    env.reset(seed=0)
    for _ in range(tawdi.task_info("reaching")["horizon"]):
        env.step([0.0, 0.0])
    with pytest.raises(tawdi.TawdiError, match="the episode is over"):
        env.step([0.0, 0.0])


def test_bad_options_render_modes_and_sigmas_raise():
    with pytest.raises(tawdi.TawdiError, match="render_mode 'human' is not supported"):
        ReachingEnv(render_mode="human")
    with pytest.raises(tawdi.TawdiError, match="reset\\(\\) takes no options"):
        ReachingEnv().reset(seed=0, options={"x": 1})
    with pytest.raises(tawdi.TawdiError, match="Σ is not symmetric"):
        tawdi.rollout("reaching", sigma=[[1.0, 0.5], [0.0, 1.0]])
    with pytest.raises(tawdi.TawdiError, match=r"Σ is 3×3, expected 2×2"):
        tawdi.rollout("reaching", sigma=np.eye(3))
    with pytest.raises(tawdi.TawdiError, match=r"each side must be 1\.\.=8192"):
        tawdi.Task("reaching").render(0, 10)


def test_corrupt_files_raise_naming_the_problem(tmp_path):
    good = tawdi.rollout("reaching", episodes=1)
    path = tmp_path / "demo.jsonl"
    tawdi.save_trajectories(path, good)
    lines = path.read_text().splitlines(keepends=True)
    (tmp_path / "cut.jsonl").write_text("".join(lines[:-1]))
    with pytest.raises(tawdi.TawdiError, match="the data ends inside an episode"):
        tawdi.load_trajectories(tmp_path / "cut.jsonl")
    (tmp_path / "bad.jsonl").write_text(lines[0] + '{"kind":"step","t":0,"obs":[1.0]}\n')
    with pytest.raises(tawdi.TawdiError, match="line 2"):
        tawdi.load_trajectories(tmp_path / "bad.jsonl")
    with pytest.raises(tawdi.TawdiError, match="policy file"):
        tawdi.Policy.from_bytes(b"\x08\x00\x00\x00\x00\x00\x00\x00{}      ")
    with pytest.raises(FileNotFoundError):
        tawdi.load_policy(tmp_path / "missing.safetensors")


def test_a_policy_refuses_nan_and_wrong_shapes():
    policy = tawdi.run("reaching", "BC°", seed=0, iterations=1, epochs=2)["policy"]
    with pytest.raises(tawdi.TawdiError, match=r"observations\[1\] = NaN"):
        policy(np.array([0.0, np.nan]))
    with pytest.raises(tawdi.TawdiError, match=r"observations has shape \[2, 3\], expected \(2,\) or \(n, 2\)"):
        policy(np.zeros((2, 3)))
