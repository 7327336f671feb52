algo: ppo
env: simple_push_v3
n_envs: 32
n_timesteps: 1000000
policy: MlpPolicy
policy_kwargs: dict(net_arch=[128, 128])
n_steps: 64
batch_size: 1024
n_epochs: 10
learning_rate: 0.0007
gamma: 0.95
ent_coef: 0.0
env_kwargs: {max_cycles: 100, success_rule: held}
noise: {obs: 0.9, action: 0.0, reward: 0.0, truncate: 2.0, agents: default, dynamics: 0.0}
curriculum:
  kinds:
    obs: {step: 0.05, limit: 3.0}
    action: {step: 0.1, limit: 4.0}
    reward: {step: 1.0, limit: 60.0}
  threshold: 0.9
  eval_freq: 100000
  n_eval_episodes: 100
  patience: 10
