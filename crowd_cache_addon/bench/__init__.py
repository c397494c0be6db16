"""Benchmarks of the `bench` command (docs/benchmarks.md): one function per section, each run in
its own process by runner.py, which gathers results.json, the plots and the printed table."""
