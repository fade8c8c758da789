"""Faces of a run's results: ``figures`` (matplotlib figures from summaries and traces),
``animate`` (GIFs of a policy's trial) and ``reproduce`` (``armrl reproduce``: the paper's
experiments and armrl's learners over seeds, into one self-contained HTML report). Importing the
package imports none of them, so a runner can draw its figures without loading the job
registry that ``reproduce`` runs jobs through."""
