"""Readers and writers at the edge: YAML world models, operator files, experiments."""
