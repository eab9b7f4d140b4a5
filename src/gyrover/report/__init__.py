"""The report of ``gyrover reproduce``: a document of sections, and the sections.

* :mod:`~gyrover.report.document` - :class:`Section` and :class:`Report` (Markdown and one
  self-contained HTML file);
* :mod:`~gyrover.report.experiments` - the paper's experiments of Sec. 7, one section each;
* :mod:`~gyrover.report.roa` - the regions-of-attraction section;
* :mod:`~gyrover.report.reproduce` - :func:`~gyrover.report.reproduce.reproduce`, which runs
  them all.

The report sits on the studies (:mod:`gyrover.studies`), never the other way round. This
``__init__`` imports only the document, so a section elsewhere (the full robot's, the LQR
comparison) can use :class:`Section` without loading the experiments.
"""

from __future__ import annotations

from .document import Report, Section

__all__ = ["Report", "Section"]
