"""What a goal drag's move redraws (issue 7): only what shows the goal's value. The timeline's
rows, the constraint list and the skeleton tree's current joint stay as they are when only a
goal's value changed, and are redrawn for anything else; a drag's preview reaches the view and
is drawn on screen at once, inside the document's event, not an event-loop turn and Qt's update
timer later."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from defmove_gui import commands as cmd
from defmove_gui import scene
from tests.gui.conftest import mouse, wait_solved


def moved(cset, k=1, g=0, by=(1.0, 0.0, 0.0)):
    value = tuple(float(v) + d for v, d in zip(cset.constraints[k].goals[g].value, by, strict=True))
    return cmd.goal_field_edit(cset, k, g, value=value)


def test_only_goal_values_differ(window):
    cs = window.doc.cset
    assert scene.only_goal_values_differ(cs, cs)
    assert scene.only_goal_values_differ(cs, moved(cs))
    assert not scene.only_goal_values_differ(None, cs)
    timing = tuple(t + 0.01 for t in cs.constraints[1].goals[0].timing)
    assert not scene.only_goal_values_differ(cs, cmd.goal_field_edit(cs, 1, 0, timing=timing))
    assert not scene.only_goal_values_differ(cs, cmd.goal_field_edit(cs, 1, 0, frame="hip"))
    renamed = replace(
        cs, constraints=(replace(cs.constraints[0], name="other"), *cs.constraints[1:])
    )
    assert not scene.only_goal_values_differ(cs, renamed)
    fewer = replace(cs, constraints=cs.constraints[:1])
    assert not scene.only_goal_values_differ(cs, fewer)
    no_goals = replace(cs, constraints=(replace(cs.constraints[0], goals=()), *cs.constraints[1:]))
    assert not scene.only_goal_values_differ(cs, no_goals)


def test_a_goal_value_change_keeps_the_rows_and_the_list(window, qtbot, monkeypatch):
    w, doc = window, window.doc
    doc.select(constraint=1, goal=0)
    first_item = w.panel.list.item(0)
    rows_before = list(w.timeline._row_items)
    images = []
    real = w.timeline._row_image
    monkeypatch.setattr(w.timeline, "_row_image", lambda *a: images.append(a) or real(*a))
    doc.replace_set(moved(doc.cset))
    assert images == []  # no bar drawn again
    assert w.timeline._row_items == rows_before
    assert w.panel.list.item(0) is first_item  # the list not rebuilt
    assert w.panel.list.currentRow() >= 0  # the selected constraint still current
    # the goal's value is shown live in the inspector all the same
    shown = w.panel.goals.value_field.value()
    assert np.allclose(shown, doc.cset.constraints[1].goals[0].value, atol=1e-3)
    timing = tuple(t + 0.01 for t in doc.cset.constraints[1].goals[0].timing)
    doc.replace_set(cmd.goal_field_edit(doc.cset, 1, 0, timing=timing))
    assert len(images) > 0  # a timing change redraws the bars
    renamed = replace(doc.cset.constraints[0], name="renamed")
    doc.replace_set(replace(doc.cset, constraints=(renamed, *doc.cset.constraints[1:])))
    assert w.panel.list.item(0) is not first_item
    assert any("renamed" in w.panel.list.item(i).text() for i in range(w.panel.list.count()))
    wait_solved(qtbot, w)


def test_a_drag_preview_reaches_the_view_inside_the_documents_event(window, qtbot):
    w, doc, view = window, window.doc, window.view
    doc.set_frame(doc.n_frames // 2)
    qtbot.wait(20)
    at = view.project_clip_points(scene.goal_world(doc, 1, 0)[None])[0]
    mouse(view, "press", at)
    for i in range(1, 3):
        mouse(view, "move", at + i * np.array([9.0, -6.0]))
    assert w.solver.dragging
    newest = doc.revision
    qtbot.waitUntil(
        lambda: (
            w.solver.last_preview is not None and w.solver.last_preview.request.revision == newest
        ),
        timeout=10_000,
    )
    qtbot.wait(50)  # the moves' frames drawn
    poses, swapped = [], []
    real = view.set_pose
    view.set_pose = lambda *a, **k: poses.append(a[0]) or real(*a, **k)
    view.frameSwapped.connect(lambda: swapped.append(view.last_frame_samples))
    channels = np.array(doc.edited_channels[doc.frame])
    channels[3:] += 5.0  # a pose visibly different
    assert doc.show_preview(doc.frame, channels)
    # set on the view, drawn (live: no multisampling) and swapped before the event loop has run
    assert len(poses) == 1 and swapped == [0]
    expected = scene.view_state(doc).pose
    assert np.allclose(poses[0], expected)
    qtbot.wait(30)  # ... and not drawn a second time once Qt's update timer would have fired
    assert swapped == [0]
    mouse(view, "release", at + 2 * np.array([9.0, -6.0]))
    del view.set_pose
    wait_solved(qtbot, w)


def test_an_edit_keeps_the_skeleton_tree_where_it_is(window, qtbot, joint_name="lHand"):
    w, doc = window, window.doc
    tree = w.tree.tree
    doc.select(joint=doc.clip.skeleton.names.index(joint_name))
    current = tree.currentItem()
    assert current is not None
    scrolled = []
    real = tree.scrollToItem
    tree.scrollToItem = lambda *a: scrolled.append(a) or real(*a)
    doc.replace_set(moved(doc.cset))
    assert tree.currentItem() is current and scrolled == []
    other = doc.clip.skeleton.names.index("rHand")
    doc.select(joint=other)
    assert tree.currentItem() is w.tree.items[other] and len(scrolled) == 1
    del tree.scrollToItem
    wait_solved(qtbot, w)
