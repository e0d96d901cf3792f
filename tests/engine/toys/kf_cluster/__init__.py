"""Toy stages for the dask cluster test (tests/engine/test_cluster.py)."""
