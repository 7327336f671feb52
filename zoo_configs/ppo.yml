# PPO with one policy shared by all agents (parameter sharing), in rl-baselines3-zoo's
# vocabulary. n_envs counts game copies: each copy adds one sub-env per agent, so
# n_timesteps counts agent-steps, as SB3 does. Tuning notes and curves: docs/learning.md.

simple_spread_v3:  # cooperative navigation: the settings that master 3 agents (docs/learning.md)
  n_envs: 64  # game copies, stepped at once by the batched engine
  n_timesteps: !!float 10e6
  critic: central  # MAPPO's centralized critic: ahead of the local one on every seed (docs/learning.md)
  policy: MlpPolicy
  policy_kwargs: "dict(net_arch=[128, 128])"
  n_steps: 64
  batch_size: 3072  # a quarter of the rollout (64 copies x 3 agents x 64 steps): 4 minibatches
  n_epochs: 10
  learning_rate: lin_7e-4
  gamma: 0.95
  gae_lambda: 0.95
  ent_coef: 0.01
  normalize: true
  env_kwargs:
    max_cycles: 100
    agent_ids: true
    success_rule: held
  noise:
    obs: 0.0
    action: 0.0
    reward: 0.0
    truncate: 2.0
    agents: default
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

simple_push_v3:  # keep-away
  n_envs: 32  # game copies, stepped at once by the batched engine
  n_timesteps: !!float 3e6
  policy: MlpPolicy
  policy_kwargs: "dict(net_arch=[128, 128])"
  n_steps: 64
  batch_size: 1024  # 32 copies x 2 agents x 64 steps = 4 minibatches
  n_epochs: 10
  learning_rate: !!float 7e-4
  gamma: 0.95
  ent_coef: 0.0
  env_kwargs:
    max_cycles: 100
    success_rule: held
  noise: {obs: 0.0, action: 0.0, reward: 0.0, truncate: 2.0, agents: default}
  curriculum:
    kinds:
      obs: {step: 0.05, limit: 3.0}
      action: {step: 0.1, limit: 4.0}
      reward: {step: 1.0, limit: 60.0}
    threshold: 0.9
    eval_freq: 100000
    n_eval_episodes: 100
    patience: 10

simple_adversary_v3:  # physical deception
  n_envs: 32  # game copies, stepped at once by the batched engine
  n_timesteps: !!float 3e6
  policy: MlpPolicy
  policy_kwargs: "dict(net_arch=[128, 128])"
  n_steps: 64
  batch_size: 1536  # 32 copies x 3 agents x 64 steps = 4 minibatches
  n_epochs: 10
  learning_rate: !!float 7e-4
  gamma: 0.95
  ent_coef: 0.0
  env_kwargs:
    max_cycles: 100
    agent_ids: true
    success_rule: held
  noise: {obs: 0.0, action: 0.0, reward: 0.0, truncate: 2.0, agents: default}
  curriculum:
    kinds:
      obs: {step: 0.05, limit: 3.0}
      action: {step: 0.1, limit: 4.0}
      reward: {step: 1.0, limit: 60.0}
    threshold: 0.9
    eval_freq: 100000
    n_eval_episodes: 100
    patience: 10
