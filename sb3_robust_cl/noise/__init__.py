"""The noise side: truncated-normal sampling, the registry of noise kinds, and the wrappers
that apply each kind to a VecEnv."""
