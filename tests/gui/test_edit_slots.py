"""The selection's add slots without Qt: they add on what is selected, or say what to select."""

from __future__ import annotations

import pytest

from defmove_gui import commands as cmd
from defmove_gui.actions import EditActions
from defmove_gui.document import Document
from defmove_gui.edit_slots import SelectionEdits
from solver.files.bvh import read_bvh
from tests.gui.conftest import arm_set

JOINT_REFUSAL = "Select a joint first (click it in the view or the skeleton tree)"
CONSTRAINT_REFUSAL = "Select or add a constraint first (Ctrl+K)"


@pytest.fixture
def told() -> list[str]:
    return []


def _edits(doc: Document, history: cmd.History, told: list[str]) -> SelectionEdits:
    return SelectionEdits(doc, EditActions(doc, history.push), told.append)


@pytest.fixture
def doc(clip_path) -> Document:
    d = Document()
    d.load(read_bvh(clip_path), arm_set(clip_path))
    return d


def test_without_a_clip_nothing_is_added_and_nothing_told(told):
    doc, history = Document(), cmd.History()
    doc.select(joint=2, constraint=0)
    edits = _edits(doc, history, told)
    edits.add_constraint()
    edits.add_goal("position")
    assert told == [] and doc.cset == cmd.ConstraintSet() and history.commands == []


def test_with_nothing_selected_each_add_says_what_to_select(doc, told):
    doc.select(joint=-1, constraint=-1)
    before, history = doc.cset, cmd.History()
    edits = _edits(doc, history, told)
    edits.add_constraint()
    edits.add_goal("offset")
    assert told == [JOINT_REFUSAL, CONSTRAINT_REFUSAL]
    assert doc.cset == before and history.commands == []


def test_adds_a_constraint_on_the_selected_joint_and_a_goal_on_the_selected_constraint(doc, told):
    names = doc.clip.skeleton.names
    doc.select(joint=names.index("lHand"))
    edits = _edits(doc, cmd.History(), told)
    edits.add_constraint()
    assert doc.cset.constraints[-1].effector == "lHand"
    k = doc.selection.constraint
    assert k == len(doc.cset.constraints) - 1
    edits.add_goal("offset")
    assert [g.kind for g in doc.cset.constraints[k].goals] == ["offset"]
    assert told == []
