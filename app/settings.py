"""Service settings, read from the environment (prefix ``STEPOVER_``) by pydantic-settings.

Every knob of the service is here so that an instance is fully described by its environment,
which is what lets several identical, stateless instances run behind a load balancer.
"""

from __future__ import annotations

import math
import os
from typing import Annotated, Any

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict


def available_cpus() -> int:
    """CPUs this process may use: os.cpu_count(), narrowed by CPU affinity and by a cgroup v2
    CPU quota (``docker run --cpus``), which os.cpu_count() alone ignores in a container."""
    n = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    try:
        with open("/sys/fs/cgroup/cpu.max") as f:
            quota, period = f.read().split()[:2]
        if quota != "max":
            n = min(n, max(1, math.ceil(int(quota) / int(period))))
    except (OSError, ValueError):
        pass  # no cgroup v2 quota visible: no limit beyond affinity
    return max(1, n)


def _default_workers() -> int:
    return available_cpus()


class Settings(BaseSettings):
    """The service's configuration; see the README's settings table."""

    model_config = SettingsConfigDict(env_prefix="STEPOVER_", extra="ignore", frozen=True)

    workers: int = Field(
        default_factory=_default_workers,
        ge=1,
        le=256,
        description="planner processes in the pool (default: the CPUs available to the process)",
    )
    # Small on purpose: a request that waits behind more plans than fit in its time budget
    # would only end in a 504 after the wait; a quick 503 lets the client (or the load
    # balancer) go elsewhere. Size it to about time_budget_s x plans/s - workers.
    queue_depth: int = Field(
        default=4,
        ge=0,
        le=10_000,
        description="requests allowed to wait for a busy pool; beyond workers + queue_depth: 503",
    )
    max_body_bytes: int = Field(
        default=64 * 1024, ge=1024, le=64 * 1024 * 1024, description="request body limit (413)"
    )
    time_budget_s: float = Field(
        default=30.0, gt=0.0, le=3600.0, description="per-request time budget, s (504 past it)"
    )
    batch_max: int = Field(default=16, ge=1, le=1024, description="items per POST /v1/plans")
    sweep_workers: int = Field(
        default=1,
        ge=1,
        le=256,
        description="worker processes of the Dask LocalCluster that POST /v1/envelope's sweeps "
        "run on (one sweep at a time, outside the planner's pool)",
    )
    sweep_scheduler: str | None = Field(
        default=None,
        description="a running Dask scheduler (tcp://HOST:PORT) for those sweeps instead",
    )
    api_key: SecretStr | None = Field(
        default=None, description="when set, /v1 calls need 'Authorization: Bearer <key>'"
    )
    cors_origins: Annotated[list[str], NoDecode] = Field(
        default_factory=list, description="allowed CORS origins, comma-separated (none by default)"
    )
    warm_refine: bool = Field(
        default=False,
        description="the refinement runs on the second stage's NLPs, which every worker "
        "assembles at warm-up; true: HRP-2's default step times are warmed even where "
        "warm_robots leaves HRP-2 out",
    )
    # Each worker assembles the second stage's NLPs for these built-in robots' default step
    # times before it is ready (planner.api.warmup). The NLPs serve every robot (HRP-2,
    # Talos and a URDF robot share them: the robot's numbers are parameters), so a robot
    # left out costs its first request only its own gains and δ_DS table, and an NLP of a
    # phase structure not seen yet about 0.2 s (issue 26).
    warm_robots: Annotated[list[str], NoDecode] = Field(
        default_factory=lambda: ["hrp2"],
        description="built-in robots whose gains, δ_DS table and default step times every "
        "worker prepares before it counts as ready, comma-separated (default hrp2; talos "
        "adds about 1 s)",
    )
    cache_dir: str | None = Field(
        default=None,
        description="the disk cache of what is built once: the second stage's compiled node "
        "functions, Talos reduced from its URDF (planner.cache; default: "
        "$XDG_CACHE_HOME/stepover or ~/.cache/stepover); filled once, then loaded by every "
        "worker in milliseconds",
    )
    compiler: str | None = Field(
        default=None,
        description="the C compiler that fills the cache (default: cc, gcc or clang on the "
        "PATH; 'none': the node functions are interpreted, plans up to 2x slower)",
    )
    retry_after_s: int = Field(default=1, ge=1, le=3600, description="Retry-After sent with 503, s")
    test_delay_s: float = Field(
        default=0.0,
        ge=0.0,
        le=600.0,
        description="TEST ONLY: each pool task sleeps this long first (deterministic saturation)",
    )

    @field_validator("cors_origins", "warm_robots", mode="before")
    @classmethod
    def _split_list(cls, v: object) -> object:
        # A comma-separated list reads better in an environment variable than JSON does.
        if isinstance(v, str):
            return [o.strip() for o in v.split(",") if o.strip()]
        return v

    @field_validator("warm_robots")
    @classmethod
    def _known_robots(cls, v: list[str]) -> list[str]:
        # At start-up, not in a worker: a worker whose warm-up fails stays out of /readyz.
        from planner.robot.builtin import builtin_names, unavailable_builtins

        for name in v:
            if name not in builtin_names():
                raise ValueError(f"unknown robot {name!r}; built-in: {builtin_names()}")
            why = unavailable_builtins().get(name)
            if why is not None:
                raise ValueError(f"the built-in robot {name!r} {why}")
        return v

    @field_validator("api_key", mode="before")
    @classmethod
    def _empty_key_is_none(cls, v: object) -> object:
        # STEPOVER_API_KEY= (empty) must not switch on auth with an empty key.
        return None if v == "" else v

    @property
    def capacity(self) -> int:
        """Requests admitted at once: one per worker plus the queue."""
        return self.workers + self.queue_depth


def defaults(**overrides: Any) -> Settings:
    """The default settings with ``overrides``, ignoring the environment (validated).

    Used for the committed OpenAPI spec and by tests. Init arguments outrank environment
    variables in pydantic-settings, so passing every field explicitly shields the result from
    ``STEPOVER_*`` variables."""
    values = {
        name: f.default_factory() if f.default_factory is not None else f.default  # type: ignore[call-arg]
        for name, f in Settings.model_fields.items()
    }
    return Settings(**{**values, **overrides})
