"""The factored graph itself, and how a graph gets in (a FactoredGraph, its dict, a graph file or an env's kind)."""
