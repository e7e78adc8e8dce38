"""Archives of results (HDF5): crash-safe writing, reading, resume.

* :mod:`~contband.io.archive` -- :func:`write`, :func:`load`, :func:`read`,
  :func:`check_output`, :class:`ArchiveWriter` (streams points during a run);
* :mod:`~contband.io.resume` -- :func:`resume` (continue an interrupted run);
* :mod:`~contband.io.hdf5` -- the documented HDF5 layout (the only h5py importer);
* :mod:`~contband.io.journal` -- the append-only journal that makes writing crash-safe;
* :mod:`~contband.io.records` -- the in-memory model shared by all of them.
"""

from contband.io.archive import check_output as check_output
