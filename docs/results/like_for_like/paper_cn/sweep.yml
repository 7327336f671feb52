name: paper_cn_pretrain
algo: ppo
games: [simple_spread_v3]
seeds: [0, 1, 2, 3, 4]
pretrain:
  budget: 10000000
budget: 3000000
threshold: 0.9
eval_episodes: 1000
grid_episodes: 200
selection: final
methods:
  baseline:
    levels:
      obs: [0.0]
