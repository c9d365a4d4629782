# Training the shape-conditioned in-hand agent on the 16-object random-primitive pool:
#   drake-dex inhand train --config sims/train_shapes.yaml --run-dir runs/shapes
# then `drake-dex inhand export --run-dir runs/shapes --agent shapes`.
workers: 2
env:
  object: shapes  # the random-primitive pool, models/grasps/shapes (worker w: objects 8w..8w+7)
  num_copies: 8
  time_step: 0.016666666666666666
  curriculum:
    # Goals start outside the 0.4 rad success region (since 2026-12-15): in the runs before,
    # about 13 % of the goals within 0.8 rad started inside it and succeeded at once.
    min_angle: 0.4
  reward:
    # Every per-step term is a penalty, so the drop penalty must exceed their discounted
    # sum (about 100 steps at gamma 0.99), or dropping the object ends the penalties early
    # and becomes the best policy: the 150k-step run of 2026-12-12 learned exactly that
    # with drop 5, position 2, joint 0.05, action 0.002.
    # Rotation 10 / joint 0.002 (was 1 / 0.02): the penalties drowned the rotation term
    # (-0.001 against -0.07 per step in two runs, which never learned to turn the object).
    rotation: 10.0
    position: 1.0
    joint: 0.002
    action: 0.001
    drop: 20.0
    success: 1.0
ppo:
  seed: 0
  num_iterations: 100000
  rollout_steps: 64
  num_epochs: 4
  minibatch_size: 512
  learning_rate: 0.0003
  actor_hidden_sizes: [256, 256, 128]
  critic_hidden_sizes: [256, 128, 64]  # small enough to score 18,000 combinations in ~50 ms
  # Exploration noise 0.37 (not 1.0): with std 1 the joint targets random-walk ~0.2 rad/s;
  # two runs (260k and 643k steps) kept std near 1, success flat at ~0.3 and dropped often.
  init_log_std: -1.0
  sparse_weight: 10.0  # as sims/train_cuboid.yaml: the success advantage weighs 10x
  checkpoint_every: 20
  tensorboard: false
  torch_num_threads: 1
