"""The tiny study the study and fault tests share: 2 algorithms x 2 trials on swimmer, well under
a second per job."""

TINY_STUDY = """
[study]
name = "tiny"
seed = 11
environments = ["mo-swimmer-v5"]
algorithms = ["nsga2", "moead"]
trials = 2

[run]
pop_size = 6
generations = 3
episodes = 1
max_episode_steps = 100
"""
