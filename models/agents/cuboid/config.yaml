# Cuboid (4 x 8 x 20 cm) in-hand agent, sized for 2 CPU cores.
# Train: drake-dex inhand train --config models/agents/cuboid/config.yaml --run-dir runs/cuboid
workers: 2
env:
  object: cuboid
  num_copies: 8
  time_step: 0.016666666666666666
ppo:
  seed: 0
  num_iterations: 100000
  rollout_steps: 64
  num_epochs: 4
  minibatch_size: 512
  learning_rate: 0.0003
  actor_hidden_sizes: [256, 256, 128]
  critic_hidden_sizes: [256, 128, 64]  # small enough to score 18,000 combinations in ~50 ms on 2 cores
  checkpoint_every: 20
  tensorboard: false
  torch_num_threads: 1
