"""predictors.grip.model."""
