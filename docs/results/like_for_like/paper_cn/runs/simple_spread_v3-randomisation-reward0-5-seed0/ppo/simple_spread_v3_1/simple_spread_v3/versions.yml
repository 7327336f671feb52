{python: 3.11.7, sb3-robust-cl: 0.1.0, stable-baselines3: 2.9.2, torch: 2.13.0+cpu,
  numpy: 2.4.6, gymnasium: 1.4.0, pettingzoo: 1.28.0, mpe2: 1.2.0, supersuit: 3.11.0,
  ray: 2.61.0}
