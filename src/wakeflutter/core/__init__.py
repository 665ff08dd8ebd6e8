"""Physical core: flow fields, sections, structure, quasi-static forces and stability.

Everything in here is a pure, vectorised function (or a small immutable object holding
parameters) of numpy arrays; no I/O, no xarray.
"""
