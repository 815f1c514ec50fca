"""sumo-svo: multi-agent driving with social value orientation on Eclipse SUMO.

    import sumo_svo
    env = sumo_svo.parallel_env(scenario="bottleneck", n_agents=20)
"""
__version__ = "0.1.0"

from .config import EnvConfig  # noqa: E402
from .env import SVOEnv, SVOParallelEnv, parallel_env  # noqa: E402

__all__ = ["EnvConfig", "SVOEnv", "SVOParallelEnv", "parallel_env", "__version__"]
