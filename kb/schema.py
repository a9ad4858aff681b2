"""The ``esec/1`` event chain (CONTRACT section 2): typed models, validation, id mapping.

Every stage shares this interface. :func:`parse_chain` is the one way in: it returns
an :class:`EventChain` or raises :class:`~kb.errors.ChainError` whose problems name
the field (``events[2].relations[0].value``) and the reason.

Relations absent from an event are UNK with confidence 0. They are simply not
written as facts; a pre-condition on them is unsatisfied but still counts in
``|Pre(u)|``, so missing evidence lowers sigma and can never make a primitive
feasible (see kb/rules/decide.lp).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from kb.errors import ChainError, Problem
from kb.vocabulary import (
    DEFAULT_DOMAIN,
    RELATION_VALUES,
    RESERVED_CONSTANTS,
    SYMMETRIC_TYPES,
    to_constant,
)

Confidence = Annotated[float, Field(ge=0.0, le=1.0)]
ObjectId = Annotated[str, Field(min_length=1, max_length=64)]
Name = Annotated[str, Field(pattern=r"^[a-z][a-z0-9_]*$", max_length=64)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Relation(_Strict):
    type: Literal["contact", "ssr", "dsr"]
    subject: ObjectId
    object: ObjectId
    value: str
    confidence: Confidence
    #: what measured it where not the image alone: "depth" (a depth image) or "box3d" (3D boxes);
    #: absent for relations read from the image (and from chains that do not say)
    source: Literal["depth", "box3d"] | None = None

    @model_validator(mode="after")
    def _value_of_type(self) -> Relation:
        allowed = RELATION_VALUES[self.type]
        if self.value not in allowed:
            raise ValueError(
                f"value {self.value!r} is not a {self.type} value; expected one of {', '.join(allowed)}"
            )
        if self.subject == self.object:
            raise ValueError(f"subject and object are both {self.subject!r}")
        return self

    def key(self) -> tuple[str, str, str]:
        """Identity within an event: symmetric types ignore the order of the pair."""
        a, b = self.subject, self.object
        if self.type in SYMMETRIC_TYPES and b < a:
            a, b = b, a
        return (self.type, a, b)


class ObjectSpec(_Strict):
    id: ObjectId
    category: Annotated[str, Field(min_length=1, max_length=64)] = "object"
    score: Confidence = 1.0
    #: overrides of the category's affordance priors, name -> confidence
    affordances: dict[Name, Confidence] | None = None

    @field_validator("affordances")
    @classmethod
    def _no_reserved_names(cls, value: dict[str, float] | None) -> dict[str, float] | None:
        reserved = sorted(set(value or ()) & RESERVED_CONSTANTS)
        if reserved:  # they are keywords or constants of the rules, not affordances
            raise ValueError(f"reserved names cannot be affordances: {', '.join(reserved)}")
        return value


class Label(_Strict):
    """The primitive really performed at an event (CONTRACT section 5): examples for ``kb learn``,
    ignored by inference. ``args`` are object ids of the document, manipulator first."""

    primitive: Name
    args: list[ObjectId] | None = None


class Event(_Strict):
    k: Annotated[int, Field(ge=0)]
    frame: Annotated[int, Field(ge=0)] | None = None
    time: Annotated[float, Field(ge=0.0)] | None = None
    #: a primitive name or {"primitive", "args"}; read as a Label
    label: Label | None = None
    relations: list[Relation] = []

    @field_validator("label", mode="before")
    @classmethod
    def _label_by_name(cls, value: Any) -> Any:
        return {"primitive": value} if isinstance(value, str) else value


class EventChain(_Strict):
    format: Literal["esec/1"]
    domain: Name = DEFAULT_DOMAIN
    objects: Annotated[list[ObjectSpec], Field(min_length=1)]
    events: Annotated[list[Event], Field(min_length=1)]

    @model_validator(mode="after")
    def _consistent(self) -> EventChain:
        problems: list[Problem] = []
        seen: dict[str, int] = {}
        for i, obj in enumerate(self.objects):
            if obj.id in seen:
                problems.append(Problem(f"objects[{i}].id", f"duplicate id {obj.id!r} (also objects[{seen[obj.id]}])"))
            seen.setdefault(obj.id, i)
        for e, event in enumerate(self.events):
            if event.k != e:
                problems.append(Problem(f"events[{e}].k",
                                        f"expected k={e} (k must be 0, 1, 2, ... in order), got {event.k}"))
            keys: dict[tuple[str, str, str], int] = {}
            for r, rel in enumerate(event.relations):
                where = f"events[{e}].relations[{r}]"
                for field in ("subject", "object"):
                    name = getattr(rel, field)
                    if name not in seen:
                        problems.append(Problem(f"{where}.{field}", f"{name!r} is not an object id"))
                key = rel.key()
                if key in keys:
                    problems.append(Problem(where, f"duplicate {rel.type} relation for ({rel.subject}, {rel.object}), "
                                                   f"already given at relations[{keys[key]}]"))
                keys.setdefault(key, r)
            for a, name in enumerate(event.label.args or () if event.label else ()):
                if name not in seen:
                    problems.append(Problem(f"events[{e}].label.args[{a}]", f"{name!r} is not an object id"))
        if problems:
            raise _Problems(problems)
        return self

    def object(self, object_id: str) -> ObjectSpec:
        return next(o for o in self.objects if o.id == object_id)

    @property
    def labelled(self) -> bool:
        return any(e.label is not None for e in self.events)


def label_problems(chain: EventChain, primitives: set[str]) -> list[Problem]:
    """Labels naming a primitive the domain does not define (``primitives``: its library's names)."""
    known = ", ".join(sorted(primitives))
    return [Problem(f"events[{e}].label.primitive",
                    f"{event.label.primitive!r} is not a primitive of domain {chain.domain!r}; known: {known}")
            for e, event in enumerate(chain.events) if event.label and event.label.primitive not in primitives]


class _Problems(ValueError):
    """Carries located problems out of a model validator."""

    def __init__(self, problems: list[Problem]):
        self.problems = problems
        super().__init__("; ".join(map(str, problems)))


def _loc(parts: tuple[Any, ...]) -> str:
    out = ""
    for part in parts:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def parse_chain(data: Any) -> EventChain:
    """Validate a decoded JSON document as ``esec/1``; raise :class:`ChainError` naming each field."""
    if isinstance(data, EventChain):
        return data
    try:
        return EventChain.model_validate(data)
    except ValidationError as exc:
        problems: list[Problem] = []
        for err in exc.errors():
            inner = err.get("ctx", {}).get("error")
            if isinstance(inner, _Problems):
                problems.extend(inner.problems)
                continue
            # drop pydantic's internal tags (e.g. 'function-after[...]') from the location
            parts = tuple(p for p in err["loc"] if not (isinstance(p, str) and "[" in p))
            msg = err["msg"].removeprefix("Value error, ")
            problems.append(Problem(_loc(parts), msg))
        raise ChainError(problems) from exc


class SymbolTable:
    """A bijection between the caller's object ids and safe, readable solver constants.

    ``"Hand #1"`` becomes ``hand_1``; clashes get a numeric suffix; ids that do not
    start with a letter get the prefix ``o_``.
    """

    def __init__(self, ids: list[str]):
        self.to_asp: dict[str, str] = {}
        self.to_id: dict[str, str] = {}
        for object_id in ids:
            base = to_constant(object_id, prefix="o")
            constant, n = base, 1
            while constant in self.to_id:
                n += 1
                constant = f"{base}_{n}"
            self.to_asp[object_id] = constant
            self.to_id[constant] = object_id

    @classmethod
    def of(cls, chain: EventChain) -> SymbolTable:
        return cls([o.id for o in chain.objects])


def category_constant(category: str) -> str:
    """The solver constant of a category name (EPIC's ``bean:green`` -> ``bean_green``)."""
    return to_constant(category, prefix="c")


__all__ = [
    "Event",
    "EventChain",
    "Label",
    "ObjectSpec",
    "Relation",
    "SymbolTable",
    "category_constant",
    "label_problems",
    "parse_chain",
]
