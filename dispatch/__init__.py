"""Sending jobs to workers by dotted name: a local process pool, or an RQ queue on Redis."""
