"""Thin adapters around third-party APIs (FCL, OMPL, Pinocchio, HiGHS, trimesh).

Nothing outside this package touches those libraries' objects directly, except
through the functions here.
"""
