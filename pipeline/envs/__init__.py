"""Reinforcement-learning environments over the project's own dynamics (:mod:`pipeline.dynamics`).

- :mod:`pipeline.envs.quadrotor`: the gymnasium environment (one vehicle, integrated with
  :func:`pipeline.dynamics.step`);
- :mod:`pipeline.envs.vector`: the batched vector environment used for training.
- :mod:`pipeline.envs.batched`: the same equations of motion vectorised over N vehicles
  (tested against :func:`pipeline.dynamics.step` to 1e-9).
"""
