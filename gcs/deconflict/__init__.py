"""Stage 3: exact 4D conflict detection and avoidance path planning (pure numpy, no I/O)."""
