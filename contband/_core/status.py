"""Why a branch ended: an enum whose values are the messages users read."""

from enum import Enum


class Status(Enum):
    """Final state of a continuation run.

    The value is the user-facing message; ``Status.X.success`` says whether the
    requested range was covered.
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
