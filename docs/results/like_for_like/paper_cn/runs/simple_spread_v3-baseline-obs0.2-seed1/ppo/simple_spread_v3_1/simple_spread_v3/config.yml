algo: ppo
env: simple_spread_v3
n_envs: 64
n_timesteps: 3000000
critic: central
policy: MlpPolicy
policy_kwargs: dict(net_arch=[128, 128])
n_steps: 64
batch_size: 3072
n_epochs: 10
learning_rate: lin_7e-4
gamma: 0.95
gae_lambda: 0.95
ent_coef: 0.01
normalize: true
env_kwargs: {max_cycles: 100, agent_ids: true, success_rule: held}
noise: {obs: 0.2, action: 0.0, reward: 0.0, truncate: 2.0, agents: default, dynamics: 0.0}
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
