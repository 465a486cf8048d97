"""Joint names: the H-Anim 1.1 and 2.0 tables, naming families, resolving a name on a skeleton."""
