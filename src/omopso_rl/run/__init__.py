"""One run: its spec and execution, its folder and config.json, held-out returns, paired
trials, output paths and videos of its policies."""
