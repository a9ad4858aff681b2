"""Service settings, from the environment (prefix ``ESEC_LAM_``) or a ``.env`` file.

    ESEC_LAM_PORT=8000 ESEC_LAM_WORKERS=2 ESEC_LAM_TOKEN=secret esec-lam serve
"""

from __future__ import annotations

from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from kb.vocabulary import DEFAULT_DOMAIN


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="ESEC_LAM_", env_file=".env", extra="ignore")

    host: str = "127.0.0.1"
    port: int = Field(8000, ge=1, le=65535)
    #: worker processes that solve and perceive; each is replaced after `max_tasks_per_worker`
    #: tasks, because clingo never frees the symbols it interns and a long-lived process grows
    workers: int = Field(2, ge=1, le=64)
    max_tasks_per_worker: int = Field(2000, ge=1)
    #: a worker whose resident set grew by more than this many MB since its first request (or its last task
    #: that perceived: perception's libraries load once) asks to be replaced, and the pool is (the old one
    #: finishes what it has): a task may decide one event or ten thousand, so a count of tasks alone does
    #: not bound what clingo interns (benchmarks/memory.py); 0: off
    worker_growth_mb: float = Field(50.0, ge=0)
    #: decisions each worker remembers on their exact facts, per domain (kb.memo; 0: none): a chain
    #: re-sent with one more event, or a retried append, is then looked up instead of solved again
    memo_entries: int = Field(512, ge=0, le=100_000)
    #: requests waiting for or running on a worker; beyond it: 429 with Retry-After
    queue_limit: int = Field(64, ge=1)
    #: seconds one event may take to solve (504 beyond); also the wall-clock limit of a rule check
    solve_timeout: float = Field(10.0, gt=0)
    #: seconds one request may hold a worker (a whole chain's decisions, a video's perception): past it the
    #: worker is killed, the pool replaced and the request answered 504; rules grounding without bound on a
    #: request's facts cannot hold a worker for ever
    task_timeout: float = Field(300.0, gt=0)
    #: the memory cap (address space, MB) of each worker process (503 beyond; the worker replaced). A warm worker
    #: maps about 0.7 GB, one that has perceived the bundled video about 1.6 GB (mostly libraries)
    worker_memory_mb: float = Field(4096.0, ge=512)
    #: the memory cap (address space, MB) of the child process that checks rule text (422 beyond)
    rule_check_mb: float = Field(1024.0, ge=256)
    max_upload_mb: float = Field(50.0, gt=0)
    max_body_mb: float = Field(10.0, gt=0)
    #: sessions: idle expiry, how many at once, how many events each
    session_ttl: float = Field(600.0, gt=0)
    max_sessions: int = Field(1000, ge=1)
    max_session_events: int = Field(10_000, ge=1)
    #: bearer token for changing the knowledge base; none configured = changes disabled
    token: str | None = None
    #: the KB served (rules/ and domains/); unset: $XDG_DATA_HOME/esec-lam/kb, the bundled rules and domains
    #: linked in and installed domains written there (service.datadir), never into the package
    kb_dir: Path | None = None
    default_domain: str = DEFAULT_DOMAIN
    def kb_root(self) -> Path:
        from service.datadir import data_root
        return Path(self.kb_dir) if self.kb_dir is not None else data_root()

    #: identical requests answered from memory (a decision is a pure function of KB and input)
    cache_entries: int = Field(512, ge=0)
