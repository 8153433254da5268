"""After training: results tables and seed statistics, plots, the report, playing and exporting a checkpoint."""
