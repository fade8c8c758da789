"""One module per result family: where each preset's numbers come from.

``contact`` (the demo job), ``paper_force`` (paper Sec. 4), ``paper_tracking`` (paper Sec. 5),
``force`` (the TD learner and the hybrids on force tracking), ``tracking`` (Sec. 5 compensators
and peers)."""
