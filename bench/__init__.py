"""Benchmarks: each ``bench/bench_<area>.py`` defines ``run(quick) -> dict``.

``python -m bench.run`` (``make bench``) collects them into ``logs/bench.json``.
"""
