"""What every layer stands on: config checks (one mechanism for every key), each RLlib workaround, the registry of trainers and
factored models, checkpoints that say whether they are whole, the non-finite checks, where a command writes."""
