"""The seq2seq guide and questioner: model, data, policy, train, eval (torch)."""
