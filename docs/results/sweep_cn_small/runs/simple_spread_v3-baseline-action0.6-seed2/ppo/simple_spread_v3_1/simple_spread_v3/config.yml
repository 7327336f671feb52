algo: ppo
env: simple_spread_v3
n_envs: 8
n_timesteps: 800000
policy: MlpPolicy
policy_kwargs: dict(net_arch=[128, 128])
n_steps: 128
batch_size: 512
n_epochs: 10
learning_rate: 0.0007
gamma: 0.95
gae_lambda: 0.95
ent_coef: 0.0
normalize: false
env_kwargs: {max_cycles: 50, agent_ids: true, success_rule: held, N: 2}
noise: {obs: 0.0, action: 0.6, reward: 0.0, truncate: 2.0, agents: default}
curriculum:
  kinds:
    obs: {step: 0.05, limit: 2.0}
    action: {step: 0.1, limit: 4.0}
    reward: {step: 1.0, limit: 60.0}
  threshold: 0.9
  skip_ahead: false
  eval_freq: 100000
  n_eval_episodes: 100
  probe_episodes: 100
  patience: 10
