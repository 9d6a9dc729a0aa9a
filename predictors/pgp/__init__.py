"""PGP-style lane-graph predictor: lane graph, network, features, clustering, training."""
