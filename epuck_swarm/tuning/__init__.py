"""Parameter tuning on Optuna: study files, the search space, the ask-and-tell loop, outputs."""
