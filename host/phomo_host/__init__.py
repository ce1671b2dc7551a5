"""phomo's host tools: read the LCM logs a run leaves, summarize, export, compare, plot."""

__version__ = "0.4.0"  # phomo's version (CMakeLists.txt project VERSION, host/pyproject.toml)
