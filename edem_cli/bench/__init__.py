"""Benchmark scripts users can run: `python -m edem_cli.bench.contact`."""
