"""Archives of results (HDF5): crash-safe writing, reading, resume.

One concept per module, each importing only the ones listed before it
(``tests/test_layering.py`` enforces the order, ``docs/architecture.md`` maps it):

* :mod:`~contband.io.records` -- the in-memory model shared by all of them;
  :mod:`~contband.io.journal` -- the append-only journal that makes writing crash-safe;
  :mod:`~contband.io.calls` -- stored calls (how a branch is computed again);
  :mod:`~contband.io.provenance` -- what wrote the file;
* :mod:`~contband.io.hdf5` -- the documented HDF5 layout and its format versions (the only
  h5py importer); :mod:`~contband.io.files` -- paths, locks, atomic replacement, space;
* :mod:`~contband.io.replay` -- the snapshot with the journal's newer records;
* :mod:`~contband.io.tables` -- :func:`~contband.io.tables.load`,
  :func:`~contband.io.tables.read` (branches as tables);
  :mod:`~contband.io.writer` -- :class:`~contband.io.writer.ArchiveWriter` (streams
  points during a run);
* :mod:`~contband.io.resume` -- :func:`~contband.io.resume.resume` (continue an
  interrupted run); :mod:`~contband.io.tasks` -- a surface's tasks run into an archive;
* :mod:`~contband.io.archive` -- :func:`~contband.io.archive.write` and the public
  names of all of them (``contband.load``, ``contband.write``).
"""

from contband.io.files import check_output as check_output
