"""Benchmarks: each ``bench/bench_<area>.py`` defines ``run() -> dict``; ``bench.run`` collects them."""
