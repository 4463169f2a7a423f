"""The algorithms' names in tables and figures, in the order of tables and figures.

A table that needs no algorithm import: the figures, tables and statistics read it, and the
registry's entries (:mod:`.registry`) take their display names from it. New algorithms go last,
so that existing figures keep their colours.
"""

DISPLAY_NAMES: dict[str, str] = {
    "omopso": "OMOPSO-RL",
    "omopso-plus": "OMOPSO-RL+",
    "nsga2": "NSGA-II",
    "nsga3": "NSGA-III",
    "moead": "MOEA/D",
    "smsemoa": "SMS-EMOA",
    "pgmorl": "PGMORL",
    "mopso-cd": "MOPSO-CD",
    "cmopso": "CMOPSO",
    "spea2": "SPEA2",
    "agemoea2": "AGE-MOEA-II",
    "como-cmaes": "COMO-CMA-ES",
    "cmaes-ws": "CMA-ES-WS",
    "omopso-bb": "OMOPSO-BB",
    "omopso-h": "OMOPSO-H",
}


def display_name(algorithm: str) -> str:
    """The paper's name of an algorithm (``nsga2`` -> ``NSGA-II``); unknown names unchanged."""
    return DISPLAY_NAMES.get(algorithm, algorithm)
