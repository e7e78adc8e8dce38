"""Draw ``output/loading_<mode>.png`` from ``output/loading_<mode>.json`` (run.py)."""

from __future__ import annotations

import json
import pathlib
import sys

from contband.paper import loading
from contband.plotting import save_figure

OUT = pathlib.Path(__file__).resolve().parent / "output"


def main(mode: str = "default", out: pathlib.Path = OUT) -> pathlib.Path:
    """Draw the figure of a finished run; returns its path."""
    res = json.loads((out / f"loading_{mode}.json").read_text())
    data = {m: {k: [tuple(p) for p in v] for k, v in c.items()}
            for m, c in res["curves"].items()}

    def save(axs, name):
        save_figure(axs.flat[0].figure, out / name)
        return name

    return out / loading.draw(data, res["calibrated"], save, f"loading_{mode}.png")


if __name__ == "__main__":
    mode = sys.argv[1].lstrip("-") if len(sys.argv) > 1 else "default"
    print(f"wrote {main(mode)}")
