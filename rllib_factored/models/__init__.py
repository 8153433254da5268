"""The Factored NN, what a module reads from model_config, the policy, critic and Q networks, logged transitions and the
MCTS transition model."""
