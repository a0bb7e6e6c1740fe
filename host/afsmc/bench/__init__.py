"""Benchmarks of the links (make bench-sil, make bench-vcan): not part of the data path."""
