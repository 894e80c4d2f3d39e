"""Running cases: the host driver with capacity regrowth, checkpoints and resume
(:mod:`.driver`), run files (:mod:`.io`) and vmapped ensembles (:mod:`.ensemble`)."""
