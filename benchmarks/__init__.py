"""Measured ratios of the pipeline's costs : ``python -m benchmarks`` (``make bench``)."""
