"""Why a branch ended: an enum whose values are the messages users read."""

from __future__ import annotations

from enum import Enum


class Status(Enum):
    """Final state of a continuation run.

    The value is the user-facing message; ``Status.X.success`` says whether the
    requested range was covered. The *name* (``"REACHED_END"``, ``"MAX_POINTS"``, ...)
    is what archives store, tables print and ``contband info`` shows, so a status equals
    its name and prints as it: ``Status.MAX_POINTS == "MAX_POINTS"``,
    ``str(Status.MAX_POINTS) == "MAX_POINTS"``. A branch read back
    (:attr:`contband.io.tables.BranchTable.status`) has the same ``Status`` as the
    branch that was written (``table.status is Status.MAX_POINTS``).
    """

    RUNNING = "still running"
    REACHED_END = "reached the end of the requested parameter range"
    MAX_POINTS = "stopped after the maximum number of points; raise max_points to go on"
    STEP_TOO_SMALL = (
        "the corrector did not converge even with the minimum step; lower ds_min, raise "
        "newton max_iter, or add harmonics"
    )
    MAX_HARMONICS = (
        "the error estimate exceeds the tolerance with the maximum number of harmonics "
        "h_max (the harmonic budget); raise h_max or the tolerance"
    )
    MAX_SECONDS = "stopped at the time budget max_seconds; raise it to go on"
    INTERNAL_RESONANCE = (
        "ended at an internal resonance: its fold turns the branch back onto another mode, "
        "or the resonant mode is one of the mesh"
    )
    STALLED = (
        "the branch stopped making progress: the steps shrank far below the initial one "
        "point after point (a nearly singular Jacobian)"
    )
    LEFT_DOMAIN = "the solution left the allowed domain of the continuation variable"
    STOPPED_BY_USER = "stopped by the user (KeyboardInterrupt); finished points are kept"
    START_FAILED = "the starting point did not converge; give a better initial guess"
    NO_SOLUTION = (
        "no periodic solution of the requested kind exists here; the branch's "
        "settings['refusal'] says why"
    )
    MODEL_ERROR = (
        "the model returned NaN/inf or a wrong shape, or raised; the branch's "
        "settings['model_error'] says where"
    )

    def __eq__(self, other) -> bool:
        if isinstance(other, str):  # the name, as archives and tables hold it
            return other == self.name
        return self is other

    __hash__ = Enum.__hash__  # the name's hash: consistent with == on names

    def __str__(self) -> str:
        return self.name

    @classmethod
    def named(cls, name: str) -> Status | str:
        """The status called ``name``; an unknown name (a newer archive) as it is."""
        try:
            return cls[str(name)]
        except KeyError:
            return str(name)

    @property
    def success(self) -> bool:
        """True when the requested range was covered."""
        return self is Status.REACHED_END

    @property
    def conclusive(self) -> bool:
        """True when the branch ended where the model ends it, with the reason.

        The requested end, a refusal (no periodic solution of that kind), or an internal
        resonance (its fold, or a resonance with a grid-scale mode of the mesh): the
        result is complete for what was asked, even where it does not cover the range.
        Budgets, failures and interruptions are not.
        """
        return self in (Status.REACHED_END, Status.NO_SOLUTION, Status.INTERNAL_RESONANCE)
