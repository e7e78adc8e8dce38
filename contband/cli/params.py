"""``contband params MODEL``: every parameter of a model, its unit, range and default."""

from __future__ import annotations

from contband.cli._common import MODELS, model_class


def register(sub) -> None:
    """Add the ``params`` command."""
    p = sub.add_parser("params", help="list the parameters of a model (for --set)",
                       description="List every parameter of a model: default, unit, allowed "
                                   "values, whether it can be continued (sweep --parameter, "
                                   "--fold-in) and what it means.")
    p.add_argument("model", nargs="?", default="string", help=f"model: {', '.join(MODELS)}")
    p.set_defaults(run=run)


def table(name: str) -> str:
    """The parameter table of the model called ``name``."""
    cls = model_class(name)
    rows = []
    for par in cls.parameters:
        allowed = par.describe_range()
        if par.kind == "choice":
            allowed = "{" + ", ".join(par.choices) + "}"
        elif par.kind == "int":
            allowed += " (integer)"
        rows.append((par.name, f"{par.default:g}" if isinstance(par.default, float)
                     else str(par.default), par.unit, allowed,
                     "yes" if par.name in cls.continuable else "no", par.doc))
    heads = ("name", "default", "unit", "allowed", "continuable", "description")
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(heads[:-1])]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths) + "  {}"
    lines = [f"parameters of model '{name}' ({cls.__name__}); set with --set NAME=VALUE",
             fmt.format(*heads)]
    lines += [fmt.format(*r) for r in rows]
    return "\n".join(lines)


def run(args) -> int:
    """Print the table."""
    print(table(args.model))
    return 0
