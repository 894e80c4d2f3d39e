"""Running cases: the host driver with capacity regrowth, checkpoints and resume
(:mod:`.driver`), run files (:mod:`.io`), vmapped ensembles (:mod:`.ensemble`) and gradient
calibration (:mod:`.calibration`)."""
