"""The decision as typed data: CONTRACT section 3, from the reasoner to the HTTP response.

Models, not dicts, pass from kb.reasoner through the service; the routes declare them as
``response_model`` so the OpenAPI schema and the docs page show them. Optional parts are
left *unset* where they do not apply (the evidence of an idle instance, `explanation` unless
asked for, `chain` unless the input was perceived), and ``to_json`` leaves unset fields out:
the wire format is the JSON of CONTRACT section 3, field for field in this order.

The explanation is typed at its top level; its proof trees (recursive, cut by the rules that
fired) and trace entries stay JSON objects.
"""

from __future__ import annotations

import json
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

RolloutMode = Literal["greedy", "joint"]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")

    def data(self) -> dict[str, Any]:
        """The JSON object, unset fields left out."""
        return self.model_dump(exclude_unset=True)


def to_json(model: _Model, indent: int | None = None) -> str:
    """The wire form: compact unless ``indent`` (the CLI's --json)."""
    return json.dumps(model.data(), indent=indent, separators=None if indent else (",", ":"), allow_nan=False)


class Effect(_Model):
    """A relation a step's post-conditions set: type(subject, object) = value."""

    type: str
    subject: str
    object: str
    value: str


class Evidence(_Model):
    """A satisfied condition behind a decision: pre (at k-1 for `current`, at k for `next`) or post."""

    phase: Literal["pre", "post"]
    type: str
    subject: str
    object: str
    value: str
    confidence: float


class Instance(_Model):
    """A primitive instance and its score (an alternative to `current`)."""

    primitive: str
    args: list[str]
    score: float


class Current(Instance):
    """The transition that just happened at event k; sigma and evidence unset when idle."""

    k: int
    sigma: float | None = None
    evidence: list[Evidence] | None = None


class Next(Instance):
    """The best feasible instance at k (the rollout's step 1); its parts unset when idle."""

    sigma: float | None = None
    prior: float | None = None
    evidence: list[Evidence] | None = None


class Step(_Model):
    """One step of the rollout, with the relations its post-conditions set."""

    step: int
    primitive: str
    args: list[str]
    score: float
    sigma: float | None = None
    prior: float | None = None
    evidence: list[Evidence] | None = None
    effects: list[Effect]

    def instance(self) -> Next:
        """The step as `next` (its number and effects left out)."""
        return Next(**{key: value for key, value in self.data().items() if key not in ("step", "effects")})


class Segment(_Model):
    """The paper's Phi: consecutive events with the same current instance, merged."""

    primitive: str
    args: list[str]
    from_k: int
    to_k: int


class EventSummary(_Model):
    """What an earlier event reports: its current and next."""

    k: int
    current: Current
    next: Next


class WeakConstraint(_Model):
    rule: str
    text: str
    weight: int
    priority: int
    terms: list[str]


class Margin(_Model):
    """Score of the decided instance minus the runner-up's (None: no runner-up, or idle)."""

    current: float | None
    next: float | None


class Limits(_Model):
    tau_sal: float
    max_depth: int
    max_nodes: int


class EventWeight(_Model):
    k: int
    saliency: float


class Explanation(_Model):
    """The explanation of the decided event (kb.explain.explainer)."""

    text: str
    proof: dict[str, Any] | None = Field(description="tree of `current`: atom, rule (file:line), children")
    proof_next: dict[str, Any] | None = Field(description="the same for `next`")
    weak_constraints: list[WeakConstraint]
    margin: Margin
    trace: list[dict[str, Any]] = Field(description="the saliency-guided trace: k, for, phase, relation, "
                                                    "confidence, changed, saliency")
    events: list[EventWeight]
    primitive_saliency: list[dict[str, Any]]
    idle: dict[str, Any] | None = Field(description="for an idle `current`: the closest instance, what it lacked")
    limits: Limits


class EventDecision(_Model):
    """One event's decision: current, next, the alternatives, the rollout."""

    current: Current
    next: Next
    alternatives: list[Instance]
    rollout: list[Step]
    rollout_mode: RolloutMode
    roles: dict[str, list[str]]
    next_alternatives: list[Instance] | None = Field(
        default=None, description="the runners-up of `next`, best first, as the look-ahead ranks step 1 "
                                  "(greedy rollout only; joint ranks whole plans, and leaves it out)")
    explanation: Explanation | None = None

    def summary(self) -> EventSummary:
        return EventSummary(k=self.current.k, current=self.current, next=self.next)

    def fields(self) -> dict[str, Any]:
        """The fields set, as models (to extend this decision into a response)."""
        return {name: getattr(self, name) for name in type(self).model_fields if name in self.model_fields_set}


class Decision(EventDecision):
    """The response of `esec-lam infer` and POST /v1/infer: the last event's decision, every
    event's current and next, the segments; `chain` where the input was perceived."""

    segments: list[Segment]
    per_event: list[EventSummary]
    domain: str
    library: str | None = Field(None, description="the learned library of the domain that decided it (a file of "
                                                  "domains/<domain>/learned/, KB root relative), absent where the "
                                                  "domain's own rules did")
    chain: dict[str, Any] | None = Field(None, description="the extracted esec/1 chain (video or detections in)")
    detections: dict[str, Any] | None = Field(
        None, description="what perception saw, where asked for (video or detections in): a detections/1 document "
                          "whose every detection carries the track id the chain's objects are named by; masks left out")


class SessionDecision(EventDecision):
    """The answer to a session's append: the latest event's decision and the session's segments."""

    domain: str
    library: str | None = Field(None, description="the learned library of the domain that decided it (as Decision's)")
    chain: dict[str, Any] | None = Field(None, description="the chain perceived so far (sessions fed detections)")
    session: str
    events: int
    segments: list[Segment]


def segments(per_event: list[EventSummary]) -> list[Segment]:
    """Consecutive events with the same current instance merged."""
    out: list[Segment] = []
    for event in per_event:
        cur = event.current
        if out and out[-1].primitive == cur.primitive and out[-1].args == cur.args:
            out[-1].to_k = event.k
        else:
            out.append(Segment(primitive=cur.primitive, args=cur.args, from_k=event.k, to_k=event.k))
    return out
