"""The primitives every layer stands on: errors, seeds, run settings, policies, environments,
test problems, dominance and crowding, TOML files, OpenGL, the machine (cores, memory, worker
caps), memory estimates of a run and the installed package versions."""
