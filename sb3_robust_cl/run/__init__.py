"""The run library the commands share: a run's envs and folder layout, training one run,
evaluating one, loading its models safely, its callbacks, and the sweep's results store."""
