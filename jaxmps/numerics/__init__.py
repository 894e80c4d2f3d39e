"""Numerical kernels on fixed-capacity particle arrays: cell-list neighbour tables
(:mod:`.neighbors`), MPS operators (:mod:`.operators`), the pressure Poisson system and its
preconditioned CG solve (:mod:`.ppe`), and particle shifting (:mod:`.shifting`)."""
