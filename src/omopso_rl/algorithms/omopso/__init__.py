"""OMOPSO: the algorithm (:mod:`.algorithm`), its parameters, operators, velocity and mutation
rules, ε-archive and leaders, member evaluations and local search."""

from .algorithm import OMOPSO

__all__ = ["OMOPSO"]
