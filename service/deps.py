"""Dependencies the routers share (FastAPI's Annotated aliases)."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import Depends, Query, Request

from kb.reasoner import MAX_HORIZON, MAX_TOP_K
from service.state import ServiceState


def get_state(request: Request) -> ServiceState:
    return request.app.state.service


State = Annotated[ServiceState, Depends(get_state)]


class DecisionOptions:
    """The decision's options, as query parameters of every endpoint that decides."""

    def __init__(self,
                 horizon: Annotated[int, Query(ge=0, le=MAX_HORIZON, description="look-ahead steps")] = 3,
                 top_k: Annotated[int, Query(ge=0, le=MAX_TOP_K, description="alternatives reported")] = 3,
                 explain: Annotated[bool, Query(description="add proof trees, trace and text")] = False,
                 rollout: Annotated[Literal["greedy", "joint"], Query(description="look-ahead mode")] = "greedy"):
        self.horizon, self.top_k, self.explain, self.rollout = horizon, top_k, explain, rollout

    def as_dict(self, time_limit: float) -> dict:
        return {"horizon": self.horizon, "top_k": self.top_k, "explain": self.explain, "rollout": self.rollout,
                "time_limit": time_limit}


DecisionQuery = Annotated[DecisionOptions, Depends()]
