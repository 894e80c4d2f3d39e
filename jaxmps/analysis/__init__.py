"""Host-side post-processing and reference solutions: trace signals (:mod:`.signals`), wave-gauge
readings (:mod:`.waves`), Boussinesq / Serre solitary-wave solutions (:mod:`.boussinesq`) and the
linear stability of the particle lattice (:mod:`.stability`)."""
