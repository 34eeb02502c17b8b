"""The gait: the continuous crawl (:mod:`.crawl`), planned into a :class:`~.walk.Walk` (ticks,
footfalls, summary) by :func:`.walk.plan_walk` (the first generation, ``static``, was retired)."""
