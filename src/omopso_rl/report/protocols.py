"""The report's protocols: which returns, reference points and EUM weights its tables use.

- ``paper`` (the default): the paper's numbers, unchanged: undiscounted held-out returns, HV
  normalised on the study's own final sets (reference point 1.1), and beside it the absolute
  HV at the undiscounted reference point of ``data/reference_points.csv`` (its ``pgmorl`` rows).
- ``morl-baselines``: the morl-baselines / openrlbenchmark convention (also C-MORL's):
  held-out returns discounted with γ = 0.99, the absolute HV at -100 per objective, EUM over
  ``equally_spaced_weights(m, 50)``.
- ``pgmorl``: PGMORL's: undiscounted held-out returns, the absolute HV at PGMORL's origin
  (this tool's PGMORL takes it as the worst per-step returns over the horizon).

Every protocol keeps the EUM weight set of morl-baselines (:func:`~omopso_rl.analysis.indicators.
utility_weights`) and Table 1's normalised HV, IGD+ and GD+ (on the protocol's returns).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..core.errors import UserError

MORL_BASELINES_GAMMA = 0.99


@dataclass(frozen=True)
class Protocol:
    """What a report's numbers are computed on."""

    name: str
    gamma: float  # 1.0: the undiscounted held-out returns; else their γ-discounted ones
    reference_points: str  # the family of data/reference_points.csv's rows
    description: str

    @property
    def discounted(self) -> bool:
        return self.gamma != 1.0


PROTOCOLS: dict[str, Protocol] = {
    p.name: p
    for p in (
        Protocol(
            "paper",
            1.0,
            "pgmorl",
            "the paper's: undiscounted returns, HV normalised on the study's final sets",
        ),
        Protocol(
            "morl-baselines",
            MORL_BASELINES_GAMMA,
            "morl-baselines",
            "morl-baselines': returns discounted with gamma 0.99, reference point -100 per "
            "objective, EUM over equally_spaced_weights(m, 50)",
        ),
        Protocol(
            "pgmorl",
            1.0,
            "pgmorl",
            "PGMORL's: undiscounted returns, reference point at PGMORL's origin",
        ),
    )
}
DEFAULT_PROTOCOL = "paper"


def protocol_of(name: str) -> Protocol:
    """The protocol called ``name``; a one-line UserError for any other name."""
    if name not in PROTOCOLS:
        raise UserError(f"protocol must be one of {', '.join(PROTOCOLS)}, not {name!r}")
    return PROTOCOLS[name]
