"""From a config to a Tune run: the class each trial runs, with_factored_model, classic RLlib keys, tuned-example files,
the suites, schedulers and the runner."""
