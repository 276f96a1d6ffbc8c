"""Speed and accuracy benchmarks, each against a baseline in the same run.

Run one with ``python -m benchmarks.bench_estimate`` (from the repository root). Each prints a
table and records it in ``benchmarks/RESULTS.md`` (its own section, replaced on every run)
with the machine it ran on, plus the raw figures in ``benchmarks/results/<name>.json``.
"""
