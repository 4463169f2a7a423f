"""One module per ``omopso-rl`` sub-command."""
