# Training the cuboid (4 x 8 x 20 cm) in-hand agent on 2 CPU cores:
#   drake-dex inhand train --config sims/train_cuboid.yaml --run-dir runs/cuboid
# then `drake-dex inhand export --run-dir runs/cuboid --agent cuboid`.
workers: 2
env:
  object: cuboid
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
  # The success reward weighs 10x in the policy advantage (v_sparse stays in units of
  # discounted successes, which is what scoring reads): with weight 1 an episode's ~0.3
  # successes were worth less than a tenth of its dense terms (~ -5), and four runs never
  # learned to turn the object.
  sparse_weight: 10.0
  # noise_correlation: 0.9 (AR(1) exploration noise over ~10 steps) was tried for 450k steps
  # on 2026-12-13: no better than independent noise, and the KL-adapted learning rate fell
  # to 5e-5 (1.2e-4 without). See docs/results/cuboid/README.md.
  checkpoint_every: 20
  tensorboard: false
  torch_num_threads: 1
