"""Base of the stateless strategy singletons (pressure models, paddle laws).

A strategy holds no data, only methods and class-level constants; instances of one class are
interchangeable. Equality and hash by type make them valid static arguments of ``jax.jit`` and
fields of the hashable :class:`~jaxmps.config.StaticConfig`, so a run compiles once per strategy.
"""
from __future__ import annotations


class Strategy:
    def __repr__(self) -> str:
        return f"{type(self).__name__}()"

    def __str__(self) -> str:
        return getattr(self, "name", type(self).__name__)

    def __hash__(self) -> int:
        return hash(type(self))

    def __eq__(self, other) -> bool:
        return type(self) is type(other)
