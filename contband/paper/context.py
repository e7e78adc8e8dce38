"""What every reproduction section gets: resolution mode, output folder, workers, archive.

A section is a module of :mod:`contband.paper` with ``run(ctx: Context) -> Section``.
It reads its resolution from ``ctx.mode`` ("quick", "default" or "full"), writes its
PNG figures through :meth:`Context.figure`, runs independent backbones through
:meth:`Context.runner` (local worker processes or Dask, streamed into the archive as
they finish) and its other independent cases through :meth:`Context.map`, and says what
it is doing through :meth:`Context.log`.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: The resolutions of ``contband reproduce``.
MODES = ("quick", "default", "full")


@dataclass
class Context:
    """The run a section belongs to.

    Attributes
    ----------
    mode
        "quick" (about a minute in all), "default" (within 10 minutes on 2 cores) or
        "full" (converged resolution, long).
    out
        Output folder (exists); figures go there.
    execution
        Keyword arguments of :func:`contband.execution.run_tasks` (``workers``,
        ``executor``, ``retries``).
    writer
        The run's :class:`~contband.io.archive.ArchiveWriter`, or ``None``.
    log
        Progress lines (``print`` to stderr by default; ``None`` is silent).
    keep
        A list to which :meth:`figure` appends ``(name, Figure)`` (the tests check the
        drawn figures with :func:`contband.plotting.figure_problems`); ``None`` keeps none.
    """

    mode: str = "default"
    out: Path = Path(".")
    execution: dict[str, Any] = field(default_factory=dict)
    writer: Any = None
    log_to: Callable[[str], None] | None = None
    started: float = field(default_factory=time.perf_counter)
    keep: list | None = None

    def pick(self, quick, default, full):
        """The value for this run's mode."""
        return {"quick": quick, "default": default, "full": full}[self.mode]

    def log(self, text: str) -> None:
        """One progress line, prefixed with the elapsed time."""
        line = f"[{time.perf_counter() - self.started:6.1f} s] {text}"
        if self.log_to is None:
            print(line, file=sys.stderr, flush=True)
        else:
            self.log_to(line)

    def figure(self, ax_or_fig, name: str) -> str:
        """Write a figure (axes or Figure) as ``out/name``; returns ``name``."""
        from contband.plotting import save_figure

        fig = getattr(ax_or_fig, "figure", ax_or_fig)
        if not hasattr(fig, "savefig"):  # an array of axes
            fig = ax_or_fig.flat[0].figure
        save_figure(fig, self.out / name)
        if self.keep is not None:
            self.keep.append((name, fig))
        return name

    def runner(self, surface_name: str):
        """``runner(tasks, workers)`` for :func:`contband.analyses.surface.surface`.

        The backbones run through :func:`contband.execution.run_tasks` with this run's
        workers; each finished one is stored in the archive's surface group
        ``surface_name`` at once (a killed run keeps it). A task that failed every
        attempt becomes an empty branch that says why.
        """
        from contband.io.tasks import surface_runner

        return surface_runner(self.writer, surface_name, **self.execution)

    def map(self, what: str, cases: Sequence[tuple[str, Callable[..., Any], dict]]
            ) -> dict[str, Any]:
        """``{name: function(**kwargs)}`` of independent ``cases``, over the run's workers.

        ``cases``: ``(name, function, kwargs)``; ``function`` is module level (it is
        pickled to the workers) and its result picklable. Each case runs in a fresh run
        scope (:func:`contband.execution.run_tasks`), so its bits do not depend on the
        worker count or the order; give the longest first, so that the workers finish
        together. A line is logged as each case
        ends; a case that failed stops the section with its reason (a
        :class:`~contband._core.errors.ContbandError` naming ``what`` and the case).
        """
        from contband._core.errors import ContbandError
        from contband.execution import Failure, Task, run_tasks

        tasks = [Task(function, kwargs, name) for name, function, kwargs in cases]
        if not tasks:
            return {}
        workers = min(int(self.execution.get("workers") or 1), len(tasks))
        self.log(f"{what}: {len(tasks)} cases, {workers} worker(s)"
                 if self.execution.get("executor") is None else
                 f"{what}: {len(tasks)} cases on the executor")
        done = [0]
        t0 = time.perf_counter()

        def finished(_i, task, result):
            done[0] += 1
            how = "failed" if isinstance(result, Failure) else "done"
            self.log(f"{what}: {task.name} {how} ({done[0]}/{len(tasks)}, "
                     f"{time.perf_counter() - t0:.1f} s)")

        results = run_tasks(tasks, on_result=finished, **self.execution)
        for task, result in zip(tasks, results):
            if isinstance(result, Failure):
                raise ContbandError(f"{what}: {task.name} failed: {result.error}")
        return {t.name: r for t, r in zip(tasks, results)}
