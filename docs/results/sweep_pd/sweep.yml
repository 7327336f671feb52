# The paper's comparison on physical deception: the fixed-level baseline, the lookahead
# curriculum (SkipAhead on, masteries confirmed) and domain randomisation, each kind of noise
# alone, 5 seeds; the paper shows these only as bar plots. Noise acts on the good agents only.
# ~2 h on the 2-core machine (158M agent-steps):
# - every run of a seed continues from one shared noise-free model of that seed (`pretrain`,
#   1.5M agent-steps: 0.99 held success, docs/learning.md), each with 1.5M more;
# - a from-scratch baseline at obs 1.0 keeps the paper's own protocol visible;
# - baseline levels from a pilot (the noise-free model under fixed noise, 500 episodes: held
#   success 0.98 at obs 0.5, 0.83 at 1.0; 0.87 at action 0.5, 0.15 at 1.0, 0.01 at 1.5).
name: paper_pd
algo: ppo
games: [simple_adversary_v3]
seeds: [0, 1, 2, 3, 4]
pretrain:
  budget: 1500000
budget: 1500000
threshold: 0.9
eval_episodes: 1000
methods:
  baseline:
    levels:
      obs: [0.0, 0.5, 1.0, 1.5, 2.0]
      action: [0.5, 0.75, 1.0, 1.25]
      reward: [5.0, 10.0, 20.0]
  baseline_scratch:
    budget: 3000000
    levels:
      obs: [1.0]
  curriculum:
    kinds: [obs, action, reward]
    steps: {obs: 0.05, action: 0.1, reward: 1.0}
    limits: {obs: 3.0, action: 4.0, reward: 60.0}
    skip_ahead: true
    eval_freq: 75000
    n_eval_episodes: 100
    confirm_episodes: 500
    confirm_z: 1.96         # the 95% Wilson lower bound of the confirmation above the threshold
    probe_episodes: 100
    level_budget: 375000
  randomisation:
    levels: {obs: [1.5], action: [1.0], reward: [20.0]}
