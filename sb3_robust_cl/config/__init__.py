"""Configuration: rl-zoo entries (one merge of overrides), the curriculum block, sweep files,
and the checks every value passes where it enters."""
