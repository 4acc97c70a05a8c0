"""Evaluation campaigns (the last stage): error study and benchmark problems.

Trial functions are plain, seeded, picklable functions of a parameter dict, so
the same function runs in a local process pool or on an existing Dask cluster
(:mod:`safeplan.evaluation.fanout`) and gives the same numbers.
"""
