"""sumo-svo: multi-agent driving with social value orientation on Eclipse SUMO.

    import sumo_svo
    env = sumo_svo.parallel_env(scenario="bottleneck", n_agents=20)
"""
from .config import EnvConfig
from .env import SVOEnv, SVOParallelEnv, aec_env, parallel_env
from .version import __version__

env = aec_env  # PettingZoo's module convention: `mod.env()` (AEC) next to `mod.parallel_env()`

__all__ = ["EnvConfig", "SVOEnv", "SVOParallelEnv", "aec_env", "env", "parallel_env", "__version__"]
