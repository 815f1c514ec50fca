"""Neural networks: DeepSet element encoders and the attention encoder of an agent's observation
(encoders.py), the decision policy's actor and twin critics (decision.py), and the stage-2 recognition
network (recognition.py)."""
