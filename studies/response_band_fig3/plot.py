"""Plot ``output/fig3.h5`` (A/L vs F) to ``output/fig3.png``."""

from __future__ import annotations

import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import contband  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent


def main(path=HERE / "output" / "fig3.h5", png=HERE / "output" / "fig3.png") -> int:
    tab = contband.load(path)["AB"]
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.plot(tab["F"], tab["amplitude"], "-", lw=1.2)
    for _, p in tab.special("LP"):
        ax.plot(p.data["F"], p.data["amplitude"], "ko", ms=3)
    ax.set_xlabel("F")
    ax.set_ylabel("A/L")
    ax.set_title("Band in air, V = 0.5 (cf. [KL09] Fig. 3)")
    fig.tight_layout()
    fig.savefig(png, dpi=130)
    print(png)
    return 0


if __name__ == "__main__":
    sys.exit(main(*[pathlib.Path(a) for a in sys.argv[1:]]))
