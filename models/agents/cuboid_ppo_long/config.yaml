env:
  object: cuboid
  grasps: models/grasps/cuboid_fingertips.npz
  copy_offset: 0
  num_copies: 8
  seed: 0
  time_step: 0.016666666666666666
  contact_approximation: sap
  policy_period: 0.05
  sensor_period: 0.016666666666666666
  action_scale: 0.05
  success_angle: 0.4
  goal_timeout: 10.0
  max_goals: 5
  success_at_timeout: false
  drop_distance: 0.05
  privileged_policy: false
  success_modulo_symmetry: false
  hand_friction: 0.9
  contact_stiffness: 20000.0
  impedance:
    kp: 5.0
    kd: 0.36
    torque_limit: 1.0
    gravity_compensation: true
    reflected_inertia: 0.0
  estimator:
    num_joints: 12
    joint_data_dim: 144
    shape_dim: 192
    encoding_dim: 32
    latent_dim: 32
    encoder_hidden_sizes: [256, 256]
    transition_hidden_sizes: [256, 256]
    sigma_hidden_sizes: [256, 256]
    max_position_step: 0.005
    max_rotation_step: 0.1
    joint_error_scale: 0.05
    learning_rate: 0.0001
    adam_beta1: 0.9
    adam_beta2: 0.99
    weight_decay: 1.0e-05
    max_grad_norm: 1.0
    minibatch_size: 32
    replay_rollouts: 8
    num_epochs: 1
    bptt_length: 32
    position_scale: 0.05
    rho_0: 1.0
    delta_rho: 0.0005
  model_tracking: false
  tracking:
    particles: 16
    joint_sigma: 0.01
    rotation_noise: 0.02
    position_noise: 0.001
    estimate: mean
    friction_particles: false
    friction_noise: 0.01
    trial_physics: []
    start_spread: []
    seed: 0
  reward:
    rotation: 10.0
    closeness: 0.1
    closeness_eps: 0.1
    position: 1.0
    joint: 0.002
    action: 0.001
    drop: 20.0
    success: 1.0
  randomization:
    mass_scale: [0.8, 1.2]
    friction: [0.7, 1.1]
    gain_scale: [0.8, 1.25]
    contact_stiffness_scale: [0.5, 2.0]
    q_noise_std: 0.004
    initial_pose_noise: [0.003, 0.03]
  curriculum:
    start_angle: 0.8
    min_angle: 0.4
    step: 0.1
    threshold: 0.5
    window: 50
    uniform_fraction: 0.0
ppo:
  seed: 0
  num_iterations: 30000
  rollout_steps: 256
  num_epochs: 4
  minibatch_size: 2048
  gamma_dense: 0.99
  gae_lambda_dense: 0.95
  gamma_sparse: 0.99
  gae_lambda_sparse: 0.95
  sparse_weight: 10.0
  clip_coef: 0.2
  clip_value_loss: false
  value_coef: 0.5
  entropy_coef: 0.001
  bounds_loss_coef: 0.0001
  imitation_coef: 0.0
  imitation_replay_rollouts: 1
  learning_rate: 0.0001
  min_learning_rate: 1.0e-05
  max_learning_rate: 0.0003
  kl_threshold: 0.05
  weight_decay: 1.0e-05
  max_grad_norm: 1.0
  actor_hidden_sizes: [256, 256, 128]
  critic_hidden_sizes: [256, 128, 64]
  init_log_std: -1.0
  noise_correlation: 0.0
  action_bound: 1.0
  obs_clip: 5.0
  torch_num_threads: 1
  checkpoint_every: 10
  tensorboard: false
workers: 2
backend: processes
ray_address: ''
teacher: ''
teacher_hold_angle: 0.2
teacher_squeeze_gain: 1.0
teacher_sampling:
  samples: 16
  horizon: 4
  noise: 0.3
  position_cost: 20.0
  drop_cost: 10.0
  offset_limit: 0.0
  offset_limit_cost: 200.0
  offset_at_end: false
  terminal_cost: false
  exact_contact: false
  exact_friction: false
  friction_estimate: false
  friction_memory: 0.9
  tactile_estimate: false
  middle_physics: false
  tracked_particles: 0
  particle_cost: mean
  friction_starts: 0
  stiffness_starts: 0
  elites: 1
  warm_start: true
  knots: 0
  follow_student: false
  gaits: 0
  model_time_step: 0.0
  seed: 0
teacher_copies: 0
teacher_drives: false
init_agent: cuboid_dagger_tau
