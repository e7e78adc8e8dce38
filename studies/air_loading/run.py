"""The air loading: can one loading parameter reproduce all of [KL09]'s air numbers?

A thin wrapper around :mod:`contband.paper.loading` (the ``loading`` section of
``contband reproduce``): for the paper's F(V = 0) = 0.221 (its Fig. 7 limit, "about one
fifth"), F(1.03) = 0.17 and F(1.4, A/L = 0.01) = 0.127 it finds the air density that
reproduces each, on string meshes of 12 ... 96 elements (Richardson extrapolation with the
observed order) and fluid levels 1 ... 3, and the wall distance (and box margin, --full)
that does; checks the V = 1.4 value by HB at H = 4 ... 16 and the compressibility.

Writes ``output/loading_<mode>.json`` and ``output/loading_<mode>.md`` (the section's
tables and verdict); ``plot.py`` draws ``output/loading_<mode>.png`` from the JSON.

Usage::

    python studies/air_loading/run.py            # the default resolution (about a minute)
    python studies/air_loading/run.py --full     # 96 elements, fluid level 3 (long)
    python studies/air_loading/run.py --quick
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

from threadpoolctl import threadpool_limits

from contband.paper import loading
from contband.paper.context import Context

OUT = pathlib.Path(__file__).resolve().parent / "output"


def main(mode: str = "default", out: pathlib.Path = OUT) -> dict:
    """Run the study at ``mode``; returns what was written to the JSON."""
    out.mkdir(parents=True, exist_ok=True)
    with threadpool_limits(1):
        sec = loading.run(Context(mode=mode, out=out, log_to=lambda s: print(s, flush=True)))
    d = sec.data
    res = {"mode": mode, "calibrated": d["calibrated"], "roots": d["roots"],
           "extrapolated": {k: v for k, v in d["extrapolated"].items()},
           "curves": {m: {k: list(map(list, v)) for k, v in c.items()}
                      for m, c in d["curves"].items()},
           "walls": {name: {str(n): {k: (None if r is None else r.value)
                                     for k, r in w["roots"].items()}
                            for n, w in per.items()} for name, per in d["walls"].items()},
           "hb": d["hb"], "summary": d["summary"], "seconds": sec.seconds}
    (out / f"loading_{mode}.json").write_text(json.dumps(res, indent=1, default=float))
    (out / f"loading_{mode}.md").write_text("\n\n".join([d["summary"], *sec.tables]) + "\n")
    print(d["summary"])
    return res


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_const", dest="mode", const="quick")
    g.add_argument("--full", action="store_const", dest="mode", const="full")
    ap.set_defaults(mode="default")
    main(ap.parse_args().mode)
    sys.exit(0)
