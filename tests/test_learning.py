"""SAC with the project's own networks learns a tiny driving task, past the start of updates."""
import numpy as np
import pytest

from sumo_svo.config import EnvConfig, ModelConfig, SACConfig, TrainConfig
from sumo_svo.evaluate import run_episode
from sumo_svo.policies import RandomPolicy
from sumo_svo.rl.trainer import Trainer
from tests.conftest import write_straight_scenario

pytestmark = pytest.mark.sumo  # about 45 s on 2 cores


def test_sac_learns_to_stay_on_a_straight_road(tmp_path):
    # One agent on the middle lane of a 3-lane, 120 m road; 8 s episodes. Random steering leaves the
    # road within seconds; staying on it for the whole episode needs a learned steering correction.
    folder = write_straight_scenario(tmp_path / "road", lanes=3, length=120.0)
    toml = folder / "scenario.toml"
    text = toml.read_text()
    for lane in ("road_0", "road_2"):  # spawn on the middle lane only
        zone = f'[[spawn]]\nlane = "{lane}"\nstart = 5.0\nend = 25.0\nspacing = 10.0\n'
        assert zone in text, f"the straight-road fixture changed: no spawn zone of {lane} to remove"
        text = text.replace(zone, "")
    toml.write_text(text)
    cfg = TrainConfig(
        env=EnvConfig(scenario=str(folder), n_agents=1, horizon=32),
        model=ModelConfig(d_vehicle=24, d_svo=8, point_hidden=16, heads=2, head_hidden=64),
        # lr 5e-4 (not 1e-3) and one torch thread: with 1e-3 the policy learned the task and then collapsed
        # before the end of the budget in about half of the runs (final success 0-50 % after 100 % at
        # 800-1200 decisions), and two threads made the run non-reproducible, so the test passed or failed by
        # chance. With 5e-4 the final policy succeeded in 90-100 % of episodes for seeds 1-4.
        sac=SACConfig(learning_starts=200, batch_size=64, buffer_size=20_000, lr=5e-4, updates_per_step=2),
        total_steps=1600, eval_every=0, eval_episodes=10, eval_agents=1, checkpoint_every=10_000, seed=1, threads=1,
    )
    trainer = Trainer(cfg, tmp_path / "run", progress=False)
    summary = trainer.run()
    assert summary["updates"] > 2000  # well past the start of updates
    learned = summary["last_eval_success"]

    from sumo_svo.env import SVOEnv

    env = SVOEnv(cfg.env)
    try:
        random_success = 100 * np.mean([run_episode(env, RandomPolicy(), 10**6 + k).summary["success"] for k in range(10)])
    finally:
        env.close()
    assert random_success <= 40.0
    assert learned >= random_success + 20.0, f"learned policy succeeded in {learned}% of episodes (random: {random_success}%)"
