"""The primitives every layer stands on: errors, seeds, run settings, policies, environments,
test problems, dominance and crowding, TOML files, OpenGL and the machine's resources."""
