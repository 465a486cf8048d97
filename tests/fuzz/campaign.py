"""The open-ended fuzz campaign behind `scripts/fuzz`: the CI tests' mutators and oracle, run
in process for as long as asked, with every finding minimized and written under fuzz-findings/.

    scripts/fuzz [--minutes N] [--engine auto|atheris|hypothesis] [--out DIR] [--targets ...]

Engines: `atheris` (coverage-guided: libFuzzer mutates the choices the mutators make, guided by
the coverage of solver/files and solver/sets; `pip install -e .[fuzz]`) when it is installed,
else `hypothesis` (random choices, a large budget). Both use the same mutators
(tests/fuzz/mutators.py) at campaign sizes (`big=True`: deep chains, long lines, huge numbers
and arrays beyond every limit) over every shared clip and every demo set, and the same oracle
(tests/fuzz/oracle.py). A crash (an exception that is not the project's refusal), a hang (a case
over the time budget, stopped by an alarm) or a non-finite output is minimized (delta debugging
over lines, then chunks, while the signature stays the same) and written as
fuzz-findings/<kind>-<target>-<hash>.{bvh,json} with a .txt beside it; the run goes on. Memory
is capped (RLIMIT_AS) so that a case that would exhaust it is a MemoryError finding, not a
machine in trouble. Exit status 1 when anything was found, 0 otherwise.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import importlib.util
import logging
import os
import random
import resource
import signal
import sys
import time
from collections.abc import Callable
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
TARGETS = ("bvh", "set", "apply")
MEMORY_CAP_BYTES = 10 * 1024**3
HANG_SECONDS = 20.0  # per 10 MB of input
# The atheris process's memory grows over large cases (some GB in minutes): past this resident
# size it saves its state and exits with RESTART, and the parent starts a fresh one.
CHILD_RSS_BYTES = int(os.environ.get("DEFMOVE_FUZZ_CHILD_RSS_MB", "3072")) * 1024**2
RESTART = 75
# No case runs longer than this: past it, it is a candidate hang (replayed in a fresh process).
MAX_ALARM_SECONDS = 300.0
# Coverage instrumentation slows Python loops: a case is a candidate hang only past this many
# times its budget, and a hang only if a plain interpreter also takes longer than the budget.
INSTRUMENTED_SLOWDOWN = 10.0


class _HangError(BaseException):
    """Raised by the alarm: a BaseException, so the oracle's `except Exception` lets it by."""


def _alarm(signum, frame):
    raise _HangError


@contextlib.contextmanager
def _time_limit(seconds: float):
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


class Campaign:
    def __init__(self, out: Path, targets: tuple[str, ...], deadline: float):
        from tests.fuzz import oracle

        self.oracle = oracle
        self.out = out
        self.targets = targets
        self.deadline = deadline
        self.cases = dict.fromkeys(TARGETS, 0)
        self.signatures: dict[str, Path] = {}
        self.started = time.monotonic()
        self.instrumented = False
        self.slow_instrumented = 0
        self.memory_only = 0
        self.restarts = 0

    # -------------------------------------------------------------------- one case
    def run(self, target: str, data: bytes) -> object | None:
        """The oracle's finding for `data` (a hang included), None if it behaves."""
        o = self.oracle
        seconds = HANG_SECONDS * max(1.0, len(data) / 10e6) * (6 if target == "apply" else 1)
        seconds = min(seconds * o.SLOWDOWN, MAX_ALARM_SECONDS)
        try:
            with _time_limit(seconds):
                if target == "bvh":
                    return o.check_bvh(data)
                text = o.from_bytes(data)
                return o.check_set(text) if target == "set" else o.check_apply(text)
        except _HangError:
            return o.Finding("hang", f"hang ({target})", f"over {seconds:.0f} s")
        except (UnicodeDecodeError, RecursionError) as exc:  # a cut inside a character
            if isinstance(exc, UnicodeDecodeError):
                return None
            return o._crash(exc)
        except MemoryError as exc:
            return o._crash(exc)

    def case(self, target: str, data: bytes) -> None:
        self.cases[target] += 1
        if target != "bvh":
            # The alarm cannot stop compiled code (a solve inside a Numba kernel): if the
            # process never comes back, the input it was on is here.
            (self.out / f".current-{target}.json").write_bytes(data)
        finding = self.run(target, data)
        if finding is None:
            return
        if finding.signature in self.signatures:
            return
        if finding.kind == "hang" and self.instrumented and not _fails_fresh(target, data):
            # Coverage instrumentation slows Python loops some 15 times: a case is a hang only
            # if it is also over its budget in a plain interpreter.
            self.slow_instrumented += 1
            return
        if "MemoryError" in finding.signature and not _fails_fresh(target, data):
            # This process's memory grows with the large cases it has run (libFuzzer's tables,
            # the allocator's fragmentation): a MemoryError counts only if a fresh interpreter,
            # under the same cap, runs out too.
            self.memory_only += 1
            return
        print(f"fuzz: {finding.kind}: {finding.signature}; minimizing", flush=True)
        try:
            small = self.minimize(target, data, finding.signature)
        except MemoryError:
            small = data
        again = self.run(target, small) or finding
        path = self.oracle.write_reproducer(self.out, target, small, again)
        self.signatures[finding.signature] = path
        print(f"fuzz: wrote {path} ({len(small)} of {len(data)} bytes)", flush=True)

    # -------------------------------------------------------------------- minimizing
    def minimize(self, target: str, data: bytes, signature: str, budget_s: float = 90.0) -> bytes:
        """Delta debugging: drop lines, then chunks of bytes, while the signature stays."""
        stop = time.monotonic() + budget_s

        def fails(candidate: bytes) -> bool:
            if time.monotonic() > stop:
                return False
            found = self.run(target, candidate)
            return found is not None and found.signature == signature

        for split, join in ((b"\n", b"\n"), (None, b"")):
            parts = (
                data.split(split) if split else [data[i : i + 64] for i in range(0, len(data), 64)]
            )
            parts = _ddmin(parts, lambda ps, j=join: fails(j.join(ps)), stop)
            data = join.join(parts)
        return data

    # -------------------------------------------------------------------- state
    def save(self, path: Path) -> None:
        """What a restarted child process carries on from (scripts/fuzz restarts its atheris
        process when its memory has grown, see RESTART)."""
        import json

        state = {
            "cases": self.cases,
            "signatures": {k: str(v) for k, v in self.signatures.items()},
            "slow_instrumented": self.slow_instrumented,
            "memory_only": self.memory_only,
            "restarts": self.restarts,
        }
        path.write_text(json.dumps(state))

    def load(self, path: Path) -> None:
        import json

        if not path.is_file():
            return
        state = json.loads(path.read_text())
        self.cases.update(state["cases"])
        self.signatures.update({k: Path(v) for k, v in state["signatures"].items()})
        self.slow_instrumented = state["slow_instrumented"]
        self.memory_only = state["memory_only"]
        self.restarts = state["restarts"]

    # -------------------------------------------------------------------- reporting
    def summary(self, minutes: float | None = None) -> str:
        if minutes is None:
            minutes = (time.monotonic() - self.started) / 60
        counts = ", ".join(f"{k} {v}" for k, v in self.cases.items() if k in self.targets)
        found = len(self.signatures)
        slow = (
            f", {self.slow_instrumented} slow only under instrumentation, {self.memory_only} out "
            f"of memory only in a grown process, {self.restarts} restarts"
        )
        return f"fuzz: {minutes:.1f} min, cases: {counts}{slow}; {found} finding(s)" + "".join(
            f"\n  {sig}: {path}" for sig, path in self.signatures.items()
        )


def _fails_fresh(target: str, data: bytes) -> bool:
    """True if `data` also fails (a hang, a crash) in a fresh, uninstrumented interpreter under
    the same memory cap."""
    import subprocess
    import tempfile

    from tests.fuzz.oracle import budget

    with tempfile.NamedTemporaryFile(suffix=".case", delete=False) as f:
        f.write(data)
    limit = 3 * budget(len(data)) + 60  # imports and the Numba cache load included
    try:
        run = subprocess.run(
            [sys.executable, "-m", "tests.fuzz.campaign", "--replay", target, f.name],
            cwd=REPO,
            capture_output=True,
            timeout=limit,
        )
        return run.returncode != 0
    except subprocess.TimeoutExpired:
        return True
    finally:
        os.unlink(f.name)


def replay(target: str, path: Path) -> int:
    """Run the oracle once on the input in `path`; print a finding and exit 1, else exit 0."""
    from tests.fuzz.oracle import check_apply, check_bvh, check_set, from_bytes

    logging.disable(logging.WARNING)
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP_BYTES, MEMORY_CAP_BYTES))
    data = path.read_bytes()
    if target == "bvh":
        finding = check_bvh(data)
    else:
        text = from_bytes(data)
        finding = check_set(text) if target == "set" else check_apply(text)
    print(finding or "ok")
    return 1 if finding else 0


def _ddmin(parts: list, fails: Callable[[list], bool], stop: float) -> list:
    """The classic delta debugging reduction of `parts` while `fails`, until time `stop`."""
    n = 2
    while len(parts) >= 2 and time.monotonic() < stop:
        chunk = max(1, len(parts) // n)
        reduced = False
        for start in range(0, len(parts), chunk):
            if time.monotonic() > stop:
                break
            candidate = parts[:start] + parts[start + chunk :]
            if candidate and fails(candidate):
                parts, n, reduced = candidate, max(n - 1, 2), True
                break
        if not reduced:
            if chunk == 1:
                break
            n = min(len(parts), n * 2)
    return parts


# ----------------------------------------------------------------------------- engines
def _make(target: str, ch) -> bytes:
    from tests.fuzz import mutators

    big = ch.integer(0, 1) == 1  # half the cases at the CI's sizes: many more cases a minute
    if target == "bvh":
        return mutators.mutate_bvh(ch, big=big, all_clips=True)
    return mutators.mutate_set(ch, big=big).encode("utf-8", "surrogatepass")


def run_hypothesis(campaign: Campaign) -> None:
    """Hypothesis draws a seed per case (a large budget, batch after batch until the deadline);
    the seed drives the mutators, so a case is the same whenever it is replayed."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    from tests.fuzz.mutators import RandomChooser

    @settings(
        max_examples=500,
        deadline=None,
        database=None,
        derandomize=False,
        suppress_health_check=list(HealthCheck),
        phases=("generate",),
    )
    @given(st.integers(0, 2**63 - 1))
    def one(seed: int) -> None:
        if time.monotonic() > campaign.deadline:
            return
        ch = RandomChooser(random.Random(seed))
        target = campaign.targets[ch.integer(0, len(campaign.targets) - 1)]
        campaign.case(target, _make(target, ch))

    while time.monotonic() < campaign.deadline:
        one()


def _rss_bytes() -> int:
    with open("/proc/self/status") as f:
        line = next(line for line in f if line.startswith("VmRSS:"))
    return int(line.split()[1]) * 1024


def run_atheris(campaign: Campaign, seconds: int, state: Path) -> None:
    """libFuzzer in this (child) process until the deadline, or until its memory has grown past
    CHILD_RSS_BYTES (the state saved, exit RESTART: the parent starts another)."""
    import atheris

    from tests.fuzz.mutators import AtherisChooser

    def one(data: bytes) -> None:
        if time.monotonic() > campaign.deadline:
            campaign.save(state)
            os._exit(0)
        if _rss_bytes() > CHILD_RSS_BYTES:
            campaign.restarts += 1
            campaign.save(state)
            os._exit(RESTART)
        fdp = atheris.FuzzedDataProvider(data)
        ch = AtherisChooser(fdp)
        target = campaign.targets[ch.integer(0, len(campaign.targets) - 1)]
        try:
            case = _make(target, ch)
        except MemoryError:  # the mutators' own product: no input to try
            return
        campaign.case(target, case)

    args = [
        sys.argv[0],
        f"-max_total_time={seconds}",
        "-timeout=0",
        "-rss_limit_mb=0",
        "-max_len=4096",
        "-len_control=0",
        f"-artifact_prefix={campaign.out}/libfuzzer-",
        "-print_final_stats=1",
        "-report_slow_units=1000000",
        "-use_cmp=0",  # no copies of compared (megabyte) strings in libFuzzer's tables
    ]
    atheris.Setup(args, one)
    atheris.Fuzz()


def _instrumented_imports() -> bool:
    """Import the parsers under atheris' coverage instrumentation; False without atheris."""
    try:
        import atheris
    except ImportError:
        return False
    importlib.import_module("solver.ik.edit")  # the Numba kernels: never instrumented
    with atheris.instrument_imports(include=["solver.files", "solver.sets", "solver.cli"]):
        for name in ("solver.cli.report", "solver.files.bvh_reader", "solver.sets.binding"):
            importlib.import_module(name)
    return True


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="scripts/fuzz", description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=30.0, help="how long to run (default 30)")
    ap.add_argument("--engine", choices=("auto", "atheris", "hypothesis"), default="auto")
    ap.add_argument("--out", type=Path, default=REPO / "fuzz-findings")
    ap.add_argument("--targets", default=",".join(TARGETS), help="bvh,set,apply")
    ap.add_argument("--seed", type=int, default=None, help="random seed (hypothesis engine)")
    ap.add_argument("--replay", nargs=2, metavar=("TARGET", "FILE"), help="run one input")
    ap.add_argument("--state", type=Path, default=None, help=argparse.SUPPRESS)  # a child
    args = ap.parse_args(argv)
    if args.replay:
        return replay(args.replay[0], Path(args.replay[1]))
    targets = tuple(t for t in args.targets.split(",") if t)
    if not targets or any(t not in TARGETS for t in targets):
        ap.error(f"--targets takes some of {','.join(TARGETS)}")
    if args.state is None and args.engine != "hypothesis" and importlib.util.find_spec("atheris"):
        return _parent(args)
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP_BYTES, MEMORY_CAP_BYTES))
    logging.disable(logging.WARNING)  # the reader's warnings (a Frames: count that disagrees)
    sys.setrecursionlimit(10_000)
    engine = args.engine
    have_atheris = engine != "hypothesis" and _instrumented_imports()
    if engine == "atheris" and not have_atheris:
        print("fuzz: atheris is not installed (pip install -e '.[fuzz]')", file=sys.stderr)
        return 2
    engine = "atheris" if have_atheris else "hypothesis"
    if "apply" in targets:
        from solver.ik import kernels

        kernels.warm_up()
    seconds = max(1, int(args.minutes * 60))
    args.out.mkdir(parents=True, exist_ok=True)
    campaign = Campaign(args.out, targets, time.monotonic() + seconds)
    campaign.instrumented = engine == "atheris"
    if campaign.instrumented:
        from tests.fuzz import oracle

        oracle.SLOWDOWN = INSTRUMENTED_SLOWDOWN
    random.seed(args.seed)
    if args.state is None:
        print(f"fuzz: {engine} engine, {args.minutes:g} min, targets {','.join(targets)}")
    if engine == "atheris" and args.state is not None:
        campaign.load(args.state)
        run_atheris(campaign, seconds + 60, args.state)
        return 0  # pragma: no cover - libFuzzer exits the process itself
    try:
        run_hypothesis(campaign)
    except KeyboardInterrupt:
        print("fuzz: interrupted", flush=True)
    print(campaign.summary(), flush=True)
    return 1 if campaign.signatures else 0


def _parent(args: argparse.Namespace) -> int:
    """The atheris campaign: child processes one after another until the time is up (a child
    restarts when its memory has grown), then the summary of them all."""
    import subprocess

    args.out.mkdir(parents=True, exist_ok=True)
    state = args.out / ".campaign-state.json"
    state.unlink(missing_ok=True)
    started = time.monotonic()
    deadline = started + args.minutes * 60
    print(f"fuzz: atheris engine, {args.minutes:g} min, targets {args.targets}", flush=True)
    code = 0
    try:
        while (left := deadline - time.monotonic()) > 5:
            child = [sys.executable, "-m", "tests.fuzz.campaign", "--minutes", f"{left / 60:.4f}"]
            child += ["--out", str(args.out), "--targets", args.targets, "--state", str(state)]
            code = subprocess.call(child, cwd=REPO)
            if code != RESTART:
                break
    except KeyboardInterrupt:
        print("fuzz: interrupted", flush=True)

    summary = Campaign(args.out, tuple(args.targets.split(",")), deadline)
    summary.load(state)
    print(summary.summary((time.monotonic() - started) / 60), flush=True)
    if code not in (0, RESTART):
        print(f"fuzz: a campaign process ended with status {code}", flush=True)
    return 1 if summary.signatures or code not in (0, RESTART) else 0


if __name__ == "__main__":
    sys.exit(main())
