"""The gaits: the continuous crawl (:mod:`.crawl`) and the first generation (:mod:`.static`),
both planned into a :class:`~.walk.Walk` (ticks, footfalls, summary) by :func:`.walk.plan_walk`."""
