"""`kernels.warm_up` compiles (or loads) the argument types real solves pass: after it, a
whole-clip solve, a one-frame solve and the editor's `solve_frame` on the demo, and a solve
whose first pass pops (the fair1 reach: the pop gate and the pull run), add no specialisation
to any compiled module's function (one would compile, or load from the cache, inside the timed
solve; a kernel array built in another memory order than the warm-up's is such a new type)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from solver.files.bvh import read_bvh
from tests.conftest import REPO

DEMO = REPO / "resources" / "demo_dance.bvh"

CHILD = """
import json, sys
import numba
import numpy as np
from solver.files.bvh import read_bvh
from solver.ik import kernels, layout_kernels, pops
from solver.ik.edit import PreparedEdit, prepare_edit
from solver.sets.binding import bind_constraint_set
from solver.sets.io import constraint_set_from_dict
from tests.solver.reach_cases import reach_case

def specialisations():
    return {
        f"{module.__name__}.{name}": len(f.signatures)
        for module in (kernels, layout_kernels, pops)
        for name, f in vars(module).items()
        if isinstance(f, numba.core.registry.CPUDispatcher)
    }

kernels.warm_up()
before = specialisations()
clip = read_bvh(sys.argv[1])
for doc in json.loads(sys.argv[2]):
    prepared = prepare_edit(clip, bind_constraint_set(constraint_set_from_dict(doc), clip))
    result = prepared.solve()
    f = int(np.flatnonzero(result.solved)[0])
    prepared.solve_frame(f, start=result.clip.channels[f])
gates = 0  # frames on which the pop gate opened: the pull's kernels ran
gate = PreparedEdit._pop_gate

def counted_gate(self, *args):
    global gates
    g = gate(self, *args)
    gates += int(np.count_nonzero(g))
    return g

PreparedEdit._pop_gate = counted_gate
for name in json.loads(sys.argv[3]):
    prepare_edit(*reach_case(name)).solve()
after = specialisations()
new = {k: [before.get(k, 0), n] for k, n in after.items() if n != before.get(k, 0)}
print(json.dumps({"new": new, "gates": gates}))
"""


def one_frame(doc: dict, t: float) -> dict:
    """`doc` with every goal active at time `t` only."""
    doc = json.loads(json.dumps(doc))
    for c in doc["constraints"]:
        for g in c.get("goals", []):
            g["timing"] = [t, t, t, t]
    return doc


def test_a_real_solve_uses_the_kernel_types_the_warm_up_compiles(tmp_path):
    names = ("demo_constraints.json", "demo_v2.json")
    docs = [json.loads((REPO / "resources" / n).read_text()) for n in names]
    t = float(read_bvh(DEMO).times[240])  # the clip's own float: exactly that frame is active
    docs += [one_frame(d, t) for d in docs]
    path = os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])
    done = subprocess.run(
        [sys.executable, "-c", CHILD, str(DEMO), json.dumps(docs), json.dumps(["fair1"])],
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": path},
        capture_output=True,
        text=True,
        check=True,
    )
    got = json.loads(done.stdout.strip().splitlines()[-1])
    assert got["new"] == {}
    assert got["gates"] > 0  # fair1's first pass pops: the gate and the pull did run
