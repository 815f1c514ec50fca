"""sumo-svo: multi-agent driving with social value orientation on Eclipse SUMO.

    import sumo_svo
    env = sumo_svo.parallel_env(scenario="bottleneck", n_agents=20)
"""
__version__ = "0.1.0"

from .config import EnvConfig  # noqa: E402
from .env import SVOEnv, SVOParallelEnv, aec_env, parallel_env  # noqa: E402

env = aec_env  # PettingZoo's module convention: `mod.env()` (AEC) next to `mod.parallel_env()`

__all__ = ["EnvConfig", "SVOEnv", "SVOParallelEnv", "aec_env", "env", "parallel_env", "__version__"]
