"""The algorithms on the Factored NN: the RLModules and ModelV2s, the learners, FastDQN, FactoredMCTS and its UCT search."""
