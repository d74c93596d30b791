"""The stages of a step; their order is fixed in edem_cli.stepper."""
