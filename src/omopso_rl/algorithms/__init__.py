"""Search algorithms over policy weights."""
