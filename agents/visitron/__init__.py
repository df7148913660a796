"""The VISITRON navigator: model, features, data, policy, train, eval and encoder pre-training (torch)."""
