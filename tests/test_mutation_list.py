"""The mutation check (studies/mutation) plants bugs by exact text: its list must match the code.

A change to a mutated line of the library makes this test fail with the entries to update
(then rerun ``nice -n 10 python studies/mutation/run.py -k <id>``).
"""

import importlib.util
import sys
from pathlib import Path

STUDY = Path(__file__).resolve().parents[1] / "studies" / "mutation"


def test_every_planted_bug_still_finds_its_original_text():
    sys.path.insert(0, str(STUDY))
    try:
        spec = importlib.util.spec_from_file_location("mutation_run", STUDY / "run.py")
        run = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(run)
    finally:
        sys.path.remove(str(STUDY))
    run.check_texts(run.MUTATIONS)  # raises SystemExit naming the stale entries
    assert len(run.MUTATIONS) >= 30
    files = {m.file for m in run.MUTATIONS}
    for core in ("harmonic_balance.py", "tracer.py", "_base.py", "stability.py", "band.py",
                 "writer.py", "replay.py", "resume.py", "linalg.py", "banded.py", "schur.py",
                 "verify.py", "resonance.py"):
        assert any(f.endswith(core) for f in files), core
    for m in run.MUTATIONS:
        for t in m.tests:
            assert (STUDY.parents[1] / t).is_file(), (m.id, t)
