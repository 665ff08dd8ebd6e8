"""Readers and writers at the edges: flow fields, coefficient tables, netCDF outputs."""
