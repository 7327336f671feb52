# The paper's comparison on keep-away: the fixed-level baseline, the lookahead curriculum
# (SkipAhead on, masteries confirmed) and domain randomisation, each kind of noise alone (the
# paper reports no pairs for keep-away), 5 seeds. Noise acts on the good agent only (the zoo
# entry's `agents: default`), as in the paper. ~1.5 h on the 2-core machine (110M agent-steps):
# - every run of a seed continues from one shared noise-free model of that seed (`pretrain`,
#   1M agent-steps: keep-away is mastered at 250k, docs/learning.md), each with 1M more;
# - a from-scratch baseline at obs 0.1 keeps the paper's own protocol visible;
# - baseline levels from a pilot (the noise-free model under fixed noise, 500 episodes: held
#   success 0.93 at obs 0.05, 0.45 at 0.1; 0.97 at action 0.3, 0.62 at 0.5, 0.01 at 1.0). The
#   held rule asks the good agent to stay within 0.1 of the goal for 10 steps, far stricter
#   than the paper's "reached at some step", so the levels are well below the paper's.
name: paper_ka
algo: ppo
games: [simple_push_v3]
seeds: [0, 1, 2, 3, 4]
pretrain:
  budget: 1000000
budget: 1000000
threshold: 0.9
eval_episodes: 1000
methods:
  baseline:
    levels:
      obs: [0.0, 0.05, 0.1, 0.15, 0.2]
      action: [0.3, 0.5, 0.7, 1.0]
      reward: [5.0, 10.0, 20.0, 40.0]
  baseline_scratch:
    budget: 2000000
    levels:
      obs: [0.1]
  curriculum:
    kinds: [obs, action, reward]
    steps: {obs: 0.05, action: 0.1, reward: 1.0}
    limits: {obs: 3.0, action: 4.0, reward: 60.0}
    skip_ahead: true
    eval_freq: 50000
    n_eval_episodes: 100
    confirm_episodes: 500
    confirm_z: 1.96         # the 95% Wilson lower bound of the confirmation above the threshold
    probe_episodes: 100
    level_budget: 250000
  randomisation:
    levels: {obs: [0.2], action: [1.0], reward: [40.0]}
