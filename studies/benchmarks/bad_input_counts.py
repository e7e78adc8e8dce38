"""Count the clear one-line refusals of ``tests/test_bad_inputs.py`` by command and API.

    python studies/benchmarks/bad_input_counts.py

Every case of the suite's lists must end in exit code 2 and exactly one ``contband:
error:`` line naming the option (the CLI), or one :class:`contband.ContbandError` line
naming the argument (the API); the test asserts it. The lists by when they came:
``CLI_CASES``, ``ARCHIVE_CLI_CASES``, ``API_CASES`` (issue 10); ``NEW_CLI_CASES``,
``FILE_CASES``, ``NEW_API_CASES`` (issue 18, first round); ``CORPUS_CLI``, ``CORPUS_API``
(issue 18, second round: malformed numbers, counts in float syntax, arities, FIFOs,
foreign HDF5 files, names too long, unknown keyword arguments); ``EDGE_CLI``, ``EDGE_API``
(issue 16's edges: non-numbers for every model's parameters, counts without an upper
bound, caps said instead of applied, options that would have no effect). The user-model faults
are in ``tests/test_model_checks.py`` and counted on their own line.
"""

from __future__ import annotations

import collections
import sys
from pathlib import Path

TESTS = Path(__file__).resolve().parents[2] / "tests"
ROUNDS = {
    "issue 10": ("CLI_CASES", "ARCHIVE_CLI_CASES", "API_CASES"),
    "issue 18 (1)": ("NEW_CLI_CASES", "FILE_CASES", "NEW_API_CASES"),
    "issue 18 (2)": ("CORPUS_CLI", "CORPUS_API"),
    "issue 16 (edges)": ("EDGE_CLI", "EDGE_API"),
}


def main() -> None:
    sys.path.insert(0, str(TESTS))
    import test_bad_inputs as t
    import test_model_checks as m

    counts = {r: collections.Counter() for r in ROUNDS}
    for rnd, lists in ROUNDS.items():
        for name in lists:
            for case in getattr(t, name):
                if name.endswith("API_CASES") or name.endswith("_API"):
                    counts[rnd]["API"] += 1
                    continue
                argv = case[0]
                counts[rnd][argv[0] if argv else "(no command)"] += 1
                for opt in ("--tol", "--threads"):
                    counts[rnd][f"  of which {opt}"] += opt in argv
    keys = sorted({k for c in counts.values() for k in c},
                  key=lambda k: (k == "API", k.startswith("  "),
                                 -sum(c[k] for c in counts.values())))
    print("| command | " + " | ".join(ROUNDS) + " | total |")
    print("|---|" + "---|" * (len(ROUNDS) + 1))
    for k in keys:
        row = [counts[r][k] for r in ROUNDS]
        print(f"| {k} | " + " | ".join(map(str, row)) + f" | {sum(row)} |")
    tot = [sum(v for k, v in counts[r].items() if not k.startswith("  ")) for r in ROUNDS]
    print("| all | " + " | ".join(map(str, tot)) + f" | {sum(tot)} |")
    planted = [f for f in m.FAULTS if f not in ("none", "velocity_ok")]  # those 2 are right
    print(f"\nuser-model faults (tests/test_model_checks.py): {len(planted)} planted "
          "faults, each a ModelError naming the method or a branch kept with MODEL_ERROR")


if __name__ == "__main__":
    main()
