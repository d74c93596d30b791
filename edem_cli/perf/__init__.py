"""Benchmark scripts users can run: `python -m edem_cli.perf.contact`."""
