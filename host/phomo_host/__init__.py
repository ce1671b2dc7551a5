"""phomo's host tools: read the LCM logs a run leaves, summarize, export, compare, plot."""
