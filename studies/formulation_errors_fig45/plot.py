"""Plot ``output/fig45.json`` to ``output/fig4.png`` and ``output/fig5.png``."""

from __future__ import annotations

import json
import pathlib
import sys

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent


def main(path=HERE / "output" / "fig45.json") -> int:
    err = json.loads(pathlib.Path(path).read_text())
    for fig, keep in (("fig4", lambda k: not k.startswith("modal_") or k in
                       ("modal_full", "modal_diag")),
                      ("fig5", lambda k: k[6:7].isdigit())):
        f, ax = plt.subplots(figsize=(5.5, 4))
        off = []
        for rad, d in err.items():
            for k, v in d.items():
                if k != "amplitude" and keep(k):
                    if np.nanmax(np.abs(v)) > 5.0:  # its resonance left the frequency range
                        off.append(f"{k}: {np.count_nonzero(np.isfinite(v))}/{len(v)} "
                                   f"crossings, up to {np.nanmax(np.abs(v)):.0f} %")
                        continue
                    ax.plot(d["amplitude"], v, ".-", ms=3, label=f"{k}, rad={rad}")
        if off:
            ax.text(0.02, 0.02, "off scale (not drawn):\n" + "\n".join(off),
                    transform=ax.transAxes, fontsize=6, va="bottom")
        ax.set_xlabel("A/L")
        ax.set_ylabel("frequency difference to full [%]")
        # from the exact agreements (1e-11 %) to the approximations (percent): symlog
        ax.set_yscale("symlog", linthresh=1e-12)
        ax.legend(fontsize=6)
        f.tight_layout()
        png = pathlib.Path(path).with_name(f"{fig}.png")
        f.savefig(png, dpi=130)
        print(png)
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
