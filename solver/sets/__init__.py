"""Constraint sets: the file model, strict JSON and schema checks, binding to a clip, goals
over time."""
