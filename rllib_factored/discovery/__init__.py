"""Graphs from data: discovery and the graph check, the screen of a graph of many groups, and both inside a run."""
