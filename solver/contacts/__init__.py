"""Foot contacts: detect them and plant the feet (../shared/specs/foot-contacts.md).

`solver.contacts.detect` finds the foot points and their contacts, `solver.contacts.plant`
writes the plant set and measures the drift, `solver.contacts.cli` is the command-line work.
Nothing is imported here: the command line's parser imports `solver.contacts.cli` for its
options without loading numpy.
"""
