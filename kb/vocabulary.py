"""The fixed vocabulary of esec/1 (CONTRACT section 1) and its spelling inside the solver.

Everything the schema validates and the knowledge base matches against is named here once.
Contact values are spelled ``t``/``n``/``unk`` in ASP because upper-case names are variables there.
"""

from __future__ import annotations

import re

RELATION_VALUES: dict[str, tuple[str, ...]] = {
    "contact": ("T", "N", "UNK"),
    "ssr": ("inside", "on", "above", "below", "around", "none", "UNK"),
    "dsr": (
        "getting_close",
        "moving_apart",
        "stable",
        "halting_together",
        "moving_together",
        "fixed_moving_together",
        "UNK",
    ),
}
RELATION_TYPES: tuple[str, ...] = tuple(RELATION_VALUES)

#: Relation types whose value does not depend on the order of the pair.
SYMMETRIC_TYPES: frozenset[str] = frozenset({"contact", "dsr"})
#: The SSR value of (b, a) that an SSR value of (a, b) implies (kb/rules/state.lp says the same).
SSR_CONVERSE: dict[str, str] = {"on": "below", "above": "below", "below": "above", "inside": "around",
                                "around": "inside", "none": "none"}

ROLES: tuple[str, ...] = ("manipulator", "tool", "recipient", "support")
#: The categories that are manipulators by prior (kb/rules/roles.lp's role_category/2 says the same):
#: perception's hand rules serve all of them; a learned library says for which it was learned.
MANIPULATOR_CATEGORIES: frozenset[str] = frozenset({"hand", "gripper", "robot_hand", "end_effector", "effector"})
AFFORDANCES: tuple[str, ...] = ("graspable", "pourable", "receiving", "cuttable", "openable")

#: What `current` and `next` are when no primitive is feasible. The primitives themselves are
#: named by the rule files only (kb.primitives reads them).
IDLE = "idle"

DOMAINS: tuple[str, ...] = ("kitchen", "assembly", "tabletop")
DEFAULT_DOMAIN = "kitchen"


def value_to_asp(value: str) -> str:
    """The solver constant for a relation value (``T`` -> ``t``, ``UNK`` -> ``unk``)."""
    return value.lower()


def value_from_asp(constant: str, relation_type: str) -> str:
    """Inverse of :func:`value_to_asp` for a known relation type."""
    for value in RELATION_VALUES[relation_type]:
        if value.lower() == constant:
            return value
    raise ValueError(f"{constant!r} is not a {relation_type} value")


#: Every value constant a rule may name, for the rule checker.
ASP_VALUES: frozenset[str] = frozenset(
    value_to_asp(v) for values in RELATION_VALUES.values() for v in values
)

#: Names the rules use as #const (replaced everywhere by clingo) or as keywords: an object
#: or category constant must never be one of them.
RESERVED_CONSTANTS: frozenset[str] = frozenset(
    {"not", "rollout", "tau_feas", "gamma", "alpha", "effect_conf", "sigma_unit", "roles", "reasoning", "scoring"})

_NOT_IDENT = re.compile(r"[^a-z0-9_]+")


def to_constant(name: str, prefix: str = "c") -> str:
    """A readable, safe clingo constant for a free-form name (``bean:green`` -> ``bean_green``).

    Not injective (``a-b`` and ``a_b`` meet); callers that need a bijection
    (object ids) resolve clashes themselves, see :class:`kb.schema.SymbolTable`.
    """
    constant = _NOT_IDENT.sub("_", name.strip().lower()).strip("_")
    if not constant or not constant[0].isalpha() or constant in RESERVED_CONSTANTS:
        constant = f"{prefix}_{constant}" if constant else prefix
    return constant
