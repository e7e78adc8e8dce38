"""Reproduce [KL09] (``contband reproduce``): every quoted number beside ours, figures.

Sections (one module each, ``run(ctx) -> Section``):

* :mod:`~contband.paper.linear` -- Fig. 2, the linear fundamental against V, vacuum and air;
* :mod:`~contband.paper.formulations` -- curve AB, Table 1 and Figs. 3-5 (§4.2);
* :mod:`~contband.paper.surfaces` -- the amplitude-frequency-velocity surface, Figs. 6-9;
* :mod:`~contband.paper.supercritical` -- free vibration at V = 1.4 (§4.3);
* :mod:`~contband.paper.convergence` -- string elements, fluid levels, harmonics;
* :mod:`~contband.paper.domain` -- what fluid domain gives the paper's "one fifth".

:mod:`~contband.paper.quotes` holds the paper's numbers as data,
:mod:`~contband.paper.report` writes ``report.md``.
"""
