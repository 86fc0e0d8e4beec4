policy: ppo_policy.npz
criterion_met: true
timesteps: 7000064
train_wall_s: 1083.1
actor_parameters: 10944
validation: 'periodic check (batched dynamics): 196/200 episodes (98.0%) end with
  |e| <= 0.01; median 4.15e-03, worst 1.15e-02'
provenance:
  code_revision: a0addd864cf255ada97cff50589ca68a8c9edd26+dirty
  packages:
    python: 3.11.7
    numpy: 1.26.4
    scipy: 1.17.1
    opencv-contrib-python-headless: 4.11.0.86
    bpy: 5.0.1
    OpenEXR: 3.5.3
    torch: 2.13.0+cpu
    stable-baselines3: 2.9.2
    gymnasium: 1.4.0
    PyYAML: 6.0.4
train_config:
  ppo:
    trajectory: random
    episode_s: 10.0
    total_timesteps: 40000000
    seed: 0
    n_envs: 128
    n_steps: 128
    batch_size: 4096
    n_epochs: 5
    learning_rate: 0.0003
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    vf_coef: 0.5
    max_grad_norm: 0.5
    log_std_init: -1.0
    net_arch:
    - 96
    - 96
    torch_threads: 1
    reward_scales:
    - 2.0
    - 0.2
    - 0.02
    action_penalty: 0.01
    box_position_m: 6.0
    box_velocity_m_s: 10.0
    box_angle_rad: 1.4
    box_rate_rad_s: 15.0
    curriculum_timesteps: 2000000
    curriculum_start: 0.3
    eval_every_timesteps: 500000
    eval_episodes: 200
    eval_seed: 12345
    success_norm: 0.01
    success_fraction: 0.95
  sim:
    rate_hz: 100.0
    camera_every_n_steps: 10
    altitude_m: 3.0
    dynamics_substeps: 2
note: 'one training from scratch (ppo.seed 0) in two sessions: 6,012,928 timesteps
  / 916 s with total_timesteps capped at 6M, then resumed from its checkpoint with
  this config until the criterion was met; train_wall_s sums both sessions (2 shared
  CPU cores, load average 5-11)'
reference_validation:
  ppo: 196/200 episodes (98.0%) end with |e| <= 0.01; median 4.15e-03, worst 1.15e-02
  lqr: 200/200 episodes (100.0%) end with |e| <= 0.01; median 7.54e-06, worst 7.29e-05
  episodes: 200
  eval_seed: 12345
  ppo_failures:
    9: 0.010525822905218953
    64: 0.010789216717018747
    67: 0.011303671889229098
    193: 0.011545473715282929
parameters:
  actor: 10944
  critic: 10657
  log_std: 4
  total: 21605
