"""Look at the 3D view alone: `python -m defmove_gui.viewport.demo_view CLIP.bvh [--up y|z]`.

Plays the clip in a `SkeletonView` with two made-up goal markers on the wrists (their activity
swinging green -> red -> green), the ghost a little behind in time, and the right wrist's
trajectory. `--shot PATH` saves one frame to PATH and quits instead of playing.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from pyqtgraph.Qt import QtCore, QtWidgets

from defmove_gui.viewport.skeleton_view import GoalMarker, SkeletonView
from solver.files.bvh import read_bvh
from solver.kinematics import end_site_positions, forward_kinematics


def _wrists(names: tuple[str, ...]) -> list[int]:
    found = [i for i, n in enumerate(names) if "hand" in n.lower() or "wrist" in n.lower()]
    return found[:2] or [len(names) - 1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("clip")
    parser.add_argument("--up", default="y")
    parser.add_argument("--frame", type=int, default=None, help="show this frame (with --shot)")
    parser.add_argument("--shot", default=None, help="save a PNG of one frame and quit")
    args = parser.parse_args(argv)

    QtCore.QCoreApplication.setAttribute(QtCore.Qt.ApplicationAttribute.AA_ShareOpenGLContexts)
    app = QtWidgets.QApplication(sys.argv[:1])
    clip = read_bvh(args.clip)
    pose = forward_kinematics(clip.skeleton, clip.channels)
    ends, _ = end_site_positions(clip.skeleton, pose)
    p = pose.p_world
    up = "xyz".index(args.up.lower())
    height = float(np.ptp(p[0, :, up]))
    wrists = _wrists(clip.skeleton.names)
    lift = np.zeros(3)
    lift[up] = 0.25 * height
    F = len(p)

    view = SkeletonView()
    view.widget.resize(1100, 760)
    view.set_skeleton(clip.skeleton, args.up, height)
    view.widget.setWindowTitle(f"SkeletonView - {args.clip}")

    def show(f: int) -> None:
        a = 0.5 - 0.5 * np.cos(2 * np.pi * f / max(F, 1))
        view.set_pose(p[f], ends[f])
        view.set_ghost_pose(p[max(f - 20, 0)])
        eff = p[f, wrists]
        view.set_effectors(eff, np.full(len(wrists), a), 0)
        view.set_goal_markers(
            [
                GoalMarker(
                    k, 0, p[f, w] + lift * (1 - k) + lift[::-1] * k, a * (1 - 0.4 * k), p[f, w]
                )
                for k, w in enumerate(wrists)
            ]
        )
        view.set_instantaneous_goals(eff + a * lift)
        view.set_trajectories(p[:, wrists[0]], p[:, wrists[0]] + lift * 0.3)
        view.set_selected_joint(wrists[0])

    view.widget.show()
    if args.shot:
        show(args.frame if args.frame is not None else F // 3)
        app.processEvents()
        view.grabFramebuffer().save(args.shot)
        return 0
    frame = [0]

    def tick() -> None:
        show(frame[0])
        frame[0] = (frame[0] + 1) % F

    timer = QtCore.QTimer()
    timer.timeout.connect(tick)
    timer.start(int(clip.frame_time * 1000))
    return app.exec()


if __name__ == "__main__":
    sys.exit(main())
