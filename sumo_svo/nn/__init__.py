"""Neural networks: DeepSet element encoders, the attention encoder of an agent's observation, and the
SAC actor and critics of the decision policy (the recognition network joins in a later stage)."""
