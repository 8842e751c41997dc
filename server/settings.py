"""Service configuration: one pydantic-settings ``Settings``, read from ``TRAFFIC_RULES_*`` variables.

Every field has an embedded default, so ``traffic-rules serve`` starts with no set-up. Code gets
the settings through :func:`get_settings` (a FastAPI dependency that tests override), never from
a module-level instance.
"""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

if TYPE_CHECKING:
    from sim.maps import MapLimits

PROJECT_ROOT = Path(__file__).resolve().parent.parent


def default_data_dir() -> Path:
    """``$XDG_DATA_HOME/traffic-rules``, else ``~/.local/share/traffic-rules`` (outside the work tree)."""
    base = os.environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share"
    return Path(base) / "traffic-rules"


class Settings(BaseSettings):
    """Everything the service can be configured with (env prefix ``TRAFFIC_RULES_``).

    Attributes:
        data_dir: holds ``traffic-rules.db`` (SQLite) and the ``maps/``, ``models/``, ``jobs/`` folders.
        api_token: bearer token of the admin routes; unset, those routes refuse everyone (401).
        shipped_models_dir: ``<dir>/*/`` model directories registered on start when not yet known.
        default_model: model used for maps uploaded without one (else the newest registered).
        scenarios_root: training jobs may read scenario folders only below this directory.
        web_assets_dir: the editor page served at ``/`` (installed beside the packages).
        cors_origins: origins whose pages may call the API (CORS); empty, the default, adds no CORS headers.
        database: where the registry's rows live: unset, SQLite in ``data_dir``; a
            ``postgresql://user:password@host:port/db`` URL (libpq syntax) for several machines
            sharing one registry (they must share ``data_dir`` too: it holds the files).
        shipped_scenarios_dir: ``<dir>/<set>/*.json`` scenarios listed read-only at ``/scenarios``.
        steps_per_second: the service clock's rate, for a timed rule asked without a time: the
            step is ``(now − the map's upload) × steps_per_second``.
    """

    model_config = SettingsConfigDict(env_prefix="TRAFFIC_RULES_", extra="forbid", frozen=True)

    data_dir: Path = Field(default_factory=default_data_dir)
    api_token: str | None = None
    shipped_models_dir: Path = PROJECT_ROOT / "models"
    default_model: str = "il"
    scenarios_root: Path = PROJECT_ROOT
    web_assets_dir: Path = PROJECT_ROOT / "web_assets"
    # Browser origins allowed to call the API from other pages; none by default (docs/DECISIONS.md).
    # From the environment as JSON: TRAFFIC_RULES_CORS_ORIGINS='["https://fleet.example"]'.
    cors_origins: list[str] = []
    database: str | None = None
    shipped_scenarios_dir: Path = PROJECT_ROOT / "scenarios"

    # Limits: every request beyond one is answered with a 4xx, never a 500 or a hang.
    max_body_bytes: int = Field(8 * 1024 * 1024, ge=1024)
    # Uploads build the map's visibility tables, which grow steeply with size (road maps on two
    # cores: 64×64 about 0.3 s to the 201, 128×128 about 4 s; docs/BENCHMARKS.md): beyond 64 a
    # request still takes seconds.
    max_map_side: int = Field(64, ge=2)
    max_map_blocks: int = Field(64 * 64, ge=4)
    max_obstacles: int = Field(4096, ge=1)
    max_groups: int = Field(64, ge=1)
    max_scenario_agents: int = Field(1000, ge=1)
    max_horizon: int = Field(5000, ge=1)
    max_agents_per_request: int = Field(2000, ge=1)
    route_wait_s: float = Field(10.0, gt=0)  # a query's longest wait for its map's preparation, then 503
    max_simulation_runs: int = Field(16, ge=1)
    max_simulation_steps: int = Field(2000, ge=1)
    max_simulation_agent_steps: int = Field(200_000, ge=1)
    max_simulations_per_client: int = Field(1, ge=1)  # queued + running, for callers without the token
    # A client's budget is shared by every worker and node (leases in the database); a lease whose
    # process died on another machine is freed after this long.
    simulation_lease_s: float = Field(900.0, gt=0)
    # A model's sidecar is checked against these before its net is built: the net's size and
    # every upload's hidden-state time grow with hidden² and k.
    max_model_k: int = Field(64, ge=1)
    max_model_hidden: int = Field(512, ge=1)
    max_sidecar_depth: int = Field(16, ge=2)

    map_cache_size: int = Field(32, ge=1)
    simulation_workers: int = Field(1, ge=1)
    max_running_jobs: int = Field(1, ge=1)
    job_poll_s: float = Field(0.5, gt=0)
    default_agent_radius: float = Field(0.3, gt=0, lt=1)
    default_agent_v_max: float = Field(0.2, gt=0, le=1)
    # A step of 0.2 s: the agents' v_max of 0.2 blocks per step is then 1 block per second, the
    # exports' defaults (1 m blocks, robots at 1 m/s; docs/DECISIONS.md). Set it to the fleet's own
    # step where robots leave out the time and a timed rule should keep their pace.
    steps_per_second: float = Field(5.0, gt=0, le=1e6)

    @field_validator("database")
    @classmethod
    def _known_database(cls, url: str | None) -> str | None:
        if url and not url.startswith(("postgresql://", "postgres://")):
            raise ValueError("must be empty (SQLite in the data directory) or a postgresql:// URL")
        return url or None

    def map_limits(self) -> MapLimits:
        """The map loader's limits, tightened to this service's."""
        # Imported here: `serve --workers N`'s supervisor reads the settings and should not pay
        # for torch and numba (about 300 MB), which `sim` brings in.
        from sim.maps import MapLimits

        return MapLimits(max_side=self.max_map_side, max_blocks=self.max_map_blocks,
                         max_obstacles=self.max_obstacles, max_groups=self.max_groups,
                         max_agents=self.max_scenario_agents, max_horizon=self.max_horizon)


@lru_cache
def get_settings() -> Settings:
    """The process's settings, read from the environment once."""
    return Settings()
