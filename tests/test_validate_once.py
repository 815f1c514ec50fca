"""A command validates its configuration once; the environment and the trainer take it as validated
unless it changed since."""
from unittest import mock

import pytest

import sumo_svo.config as config
from sumo_svo.config import EnvConfig, TrainConfig, validated


def test_validated_returns_the_checked_config_until_it_changes():
    cfg = TrainConfig(env=EnvConfig(scenario="merge")).validate()
    with mock.patch.object(config, "scenario_spawn_layout", wraps=config.scenario_spawn_layout) as reads:
        assert validated(cfg) is cfg and validated(cfg.env) is cfg.env
        assert reads.call_count == 0  # scenario.toml not read again
        cfg.env.horizon = 0  # changed after validation: checked again, and refused
        with pytest.raises(config.ConfigError, match="horizon=0"):
            validated(cfg.env)
    assert "_validated_as" not in cfg.to_dict() and "_validated_as" not in cfg.env.to_dict()


@pytest.mark.sumo
def test_the_environment_does_not_validate_a_validated_config_again(make_env):
    cfg = EnvConfig(scenario="bottleneck", n_agents=2).validate()
    with mock.patch.object(config, "scenario_spawn_layout", wraps=config.scenario_spawn_layout) as reads:
        from sumo_svo.env import SVOEnv

        env = SVOEnv(cfg)
        env.close()
        assert reads.call_count == 0
        assert env.cfg is not cfg  # its own copy: the caller's object is never shared or changed
