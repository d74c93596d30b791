"""Parameter sweeps: `edem sweep` and `edem sweep-collect` (README, "Parameter sweeps")."""
