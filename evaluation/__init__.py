"""Batch evaluation (``jde-eval``): scenarios run on private stacks, locally or on Dask."""
