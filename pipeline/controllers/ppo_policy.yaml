policy: ppo_policy.npz
criterion_met: true
timesteps: 14000000
train_wall_s: 1133.7
actor_parameters: 10944
validation: 198/200 episodes (99.0%) end with |e| <= 0.01; median 2.81e-03, worst
  1.22e-02
provenance:
  code_revision: 2ad271efcb55273b31345b5bc2e57e54a8de8e53+dirty
  packages: {python: 3.11.7, numpy: 1.26.4, scipy: 1.17.1, opencv-contrib-python-headless: 4.11.0.86,
    bpy: 5.0.1, OpenEXR: 3.5.3, torch: 2.13.0+cpu, stable-baselines3: 2.9.2, gymnasium: 1.4.0,
    PyYAML: 6.0.4}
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
    learning_rate_final: 3.0e-05
    lr_decay_start: 4000000
    lr_decay_end: 12000000
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    vf_coef: 0.5
    max_grad_norm: 0.5
    log_std_init: -1.0
    net_arch: [96, 96]
    torch_threads: 1
    reward_scales: [2.0, 0.2, 0.02]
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
  sim: {rate_hz: 100.0, camera_every_n_steps: 10, altitude_m: 3.0, dynamics_substeps: 2}
