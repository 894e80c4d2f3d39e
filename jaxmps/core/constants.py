"""Physical constants shared by the package (SI units)."""

#: standard gravity, m/s^2: the default of ``Params.gz`` (as -G) and of every reference solution
G = 9.81
