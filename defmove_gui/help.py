"""The Help › Quick start page: the five steps of a first edit."""

QUICK_START_HTML = """
<h2>Quick start: your first edit in five steps</h2>
<ol>
<li><b>Open a clip.</b> Drag a <code>.bvh</code> file onto the window (or File › Open clip…,
Ctrl+O). The demo dance opens when you start DefMove with no file.</li>
<li><b>Pick the joint to move.</b> Click it in the 3D view or in the Skeleton tree, then
<b>Ctrl+K</b> adds a constraint on it. Its priority (P1 is the most important) decides who wins
when two constraints cannot both be met.</li>
<li><b>Add a goal.</b> Scrub the timeline to the moment that matters and press <b>Ctrl+G</b>: a
goal appears at the effector's current position, fully on around that frame.</li>
<li><b>Move it.</b> Drag the goal marker in the view (hold X, Y or Z to stay on one axis) or
type exact values in the inspector. Drag the four handles of its timeline row to set when it
eases in (t0→t1), holds (t1→t2) and lets go (t2→t3), or drag the row's bar to shift all four;
Esc during a drag puts things back as they were. The clip re-solves as you go; the error
plot shows where a lower priority gives way.</li>
<li><b>Keep it.</b> File › Save constraint set (Ctrl+S) keeps the edit to reapply on other clips
(<code>defmove apply CLIP.bvh SET.json -o OUT.bvh</code> gives the same result), File › Export
clip (Ctrl+E) writes the edited BVH. Ctrl+Z / Ctrl+Shift+Z undo and redo every step.</li>
</ol>
<p><b>View:</b> orbit with Alt+left or right drag, pan with the middle button, zoom with the
wheel; <b>F</b> frames the character. <b>Timeline:</b> Space plays, ←/→ step (Shift: ten
frames), Home/End jump to the ends.</p>
"""

ABOUT_TEXT = (
    "DefMove edits motion-capture clips with prioritized inverse kinematics (after Boulic et "
    "al.): set goals on joints, rank them, and the rest of the motion keeps its life."
)
