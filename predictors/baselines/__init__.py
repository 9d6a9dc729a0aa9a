"""predictors.baselines.kinematic."""
