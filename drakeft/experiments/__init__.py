"""Experiment builders: configuration dataclasses, diagram builders and runners."""
