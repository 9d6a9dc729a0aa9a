"""GRIP+++: model, features, predictor (torch and C paths), EDL head, training."""
