"""Benchmarks (``make bench``): each ``bench_<area>.py`` measures one hot path."""
