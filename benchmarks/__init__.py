"""Measured ratios of the pipeline's costs (issue 7): ``python -m benchmarks`` (``make bench``)."""
