"""Exceptions for foreseeable failures; expected numerical failure is a Status.

Every exception the library raises on purpose derives from :class:`ContbandError`, and
its message is one line that names the parameter (or file) and what is allowed, so that
the command line prints it as ``contband: error: <message>`` and exits with code 2.

==============================  ======================================================
class                           raised when
==============================  ======================================================
:class:`ParameterError`         a value, option or combination is invalid
:class:`PathError`              an output or input path cannot be used (missing
                                directory, not writable, wrong extension, ...)
:class:`ResourceError`          the estimated memory of a request exceeds the machine's
:class:`NoSolutionError`        the requested physical answer does not exist (e.g. no
                                periodic free vibration of that mode at that speed)
:class:`SingularJacobianError`  a linear solve met a singular matrix
:class:`ArchiveError`           an archive cannot be read or written (base class)
:class:`ArchiveFormatError`     a file is not a contband archive of a known version
:class:`ArchiveLockedError`     another process is writing the same archive
:class:`ArchiveWriteError`      an I/O error (disk full, ...) while writing
:class:`ModelError`             a model's method returned NaN/inf from finite input, an
                                array of the wrong shape, or raised
==============================  ======================================================
"""


class ContbandError(Exception):
    """Base class of all contband exceptions."""


class ParameterError(ContbandError, ValueError):
    """A parameter is unknown or outside its allowed range.

    The message always names the parameter and the allowed values, so that the
    command line can print it as a one-line error.
    """


class PathError(ParameterError):
    """A file or directory given by the user cannot be used as asked."""


class ResourceError(ContbandError, MemoryError):
    """A request would need more memory (or another resource) than the machine has.

    The message states the estimate and the limit.
    """


class NoSolutionError(ContbandError):
    """The requested solution does not exist; the message says why, with the evidence."""


class SingularJacobianError(ContbandError, ArithmeticError):
    """A linear solve met a singular (or numerically singular) matrix."""


class ArchiveError(ContbandError, OSError):
    """An HDF5 archive cannot be read or written (base class of the archive errors)."""


class ArchiveFormatError(ArchiveError):
    """An HDF5 archive does not follow a known contband layout."""


class ArchiveLockedError(ArchiveError):
    """Another process holds the archive open for writing."""


class ArchiveWriteError(ArchiveError):
    """Writing an archive failed (disk full, permission, ...); earlier content is kept."""


class ContbandWarning(UserWarning):
    """Base class of contband's warnings (results that hold but deserve attention)."""


class ModelError(ContbandError):
    """A model returned something unusable or raised.

    NaN or inf from finite input, an array of the wrong shape, or an exception of the
    model's own; the message names the model's method and the quantity.
    """
