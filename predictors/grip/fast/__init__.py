"""predictors.grip.model.fast."""
