"""Training the decision policy (stage 1): the replay memory (buffer.py), the learner (sac.py,
shared-parameter SAC) and the training loop with its checkpoints and evaluations (trainer.py). What a
method changes (its SVO inputs, its training reward) is declared in methods.py and svo_sources.py."""
