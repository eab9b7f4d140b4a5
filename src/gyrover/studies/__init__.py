"""Batch studies: many runs of one scenario, judged by the task's criterion, reduced.

One module per concern, each below the report (:mod:`gyrover.report`) and the CLI:

* :mod:`~gyrover.studies.grids` - the ``LO:HI:N`` / ``A,B,C`` / ``LO:HI`` parsers;
* :mod:`~gyrover.studies.sampling` - the one start sampler (counter-based seeds);
* :mod:`~gyrover.studies.batch` - engine arguments, the success criterion of a batch (the
  task's, :meth:`gyrover.tasks.TaskSpec.judge`), the cost in trajectory steps;
* :mod:`~gyrover.studies.roa` - regions of attraction (balance against Prop. 1's D, and
  tracking over the start position);
* :mod:`~gyrover.studies.sweep` - gains or plant parameters times random starts, Monte Carlo;
* :mod:`~gyrover.studies.robustness` - seeded variations of noise, plant and start;
* :mod:`~gyrover.studies.turns` - the turn-round study of the improved line law;
* :mod:`~gyrover.studies.figures` - the paper-style figures and the study maps.

Every run's start comes from :mod:`~gyrover.studies.sampling` or a grid, every engine
argument from :func:`gyrover.scenario.engine_kwargs`, every verdict from the task.

Import from the modules (``from gyrover.studies.sweep import sweep``): this ``__init__``
re-exports nothing, so ``gyrover.studies.sweep`` and ``gyrover.studies.robustness`` are
always the modules, never the functions of the same name.
"""

