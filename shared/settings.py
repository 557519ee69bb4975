"""Service settings, layered: defaults, then a settings file (YAML), then flags
(``--set key=value``), then environment variables, each layer overriding the one before.

Environment variables: ``GOANAV_<FIELD>`` for every service (e.g. ``GOANAV_ROBOT=r2``)
and ``GOANAV_<SERVICE>_<FIELD>`` for one service (e.g. ``GOANAV_PLANNER_SWARM_SIZE=50``);
nested fields with ``__`` (``GOANAV_ZENOH__CONNECT='["tcp/10.0.0.2:7447"]'``).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar, TypeVar

import yaml
from pydantic import Field, ValidationError
from pydantic_settings import (BaseSettings, EnvSettingsSource, PydanticBaseSettingsSource,
                               SettingsConfigDict)

from .topics import DEFAULT_ROBOT
from .zconfig import ZenohSettings

S = TypeVar("S", bound="ServiceSettings")


class SettingsError(ValueError):
    """Settings that do not validate: names the source and the field."""


class ServiceSettings(BaseSettings):
    """What every service has. Subclasses set ``service`` and add their own fields."""

    model_config = SettingsConfigDict(extra="forbid", env_nested_delimiter="__",
                                      validate_default=True)
    service: ClassVar[str] = "service"

    robot: str = Field(DEFAULT_ROBOT, description="robot id used in key expressions")
    zenoh: ZenohSettings = Field(default_factory=ZenohSettings)
    log_level: str = Field("INFO", description="DEBUG, INFO, WARNING, ERROR")
    run: str = Field("", description="run id this service serves (goanav up sets it); empty: "
                     "the world makes one, the others bind to the first run they see "
                     "(shared/run.py)")
    run_silence_s: float = Field(10.0, gt=0.0, description="without a run id: wall s of "
                                 "silence of the bound run after which another run may bind")

    @classmethod
    def settings_customise_sources(cls, settings_cls, init_settings, env_settings,
                                   dotenv_settings, file_secret_settings):
        svc = EnvSettingsSource(settings_cls, env_prefix=f"GOANAV_{cls.service.upper()}_",
                                env_nested_delimiter="__", case_sensitive=False)
        common = EnvSettingsSource(settings_cls, env_prefix="GOANAV_",
                                   env_nested_delimiter="__", case_sensitive=False)
        # first wins: service env, common env, then init (file merged with flags)
        return (svc, common, init_settings)


def parse_set(items: list[str] | None) -> dict[str, Any]:
    """``["a.b=1", "c=[1, 2]"]`` -> ``{"a": {"b": 1}, "c": [1, 2]}`` (values read as YAML)."""
    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            raise SettingsError(f"--set {item!r}: expected KEY=VALUE")
        key, _, raw = item.partition("=")
        value = yaml.safe_load(raw) if raw.strip() else ""
        parts = key.strip().split(".")
        node = out
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    return out


def merge_settings(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    """``b`` over ``a``, nested maps merged key by key (``--set x.a=1 --set x.b=2`` keeps both)."""
    out = dict(a)
    for k, v in b.items():
        out[k] = merge_settings(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


_merge = merge_settings


def load_settings(cls: type[S], file: str | Path | None = None,
                  flags: dict[str, Any] | None = None) -> S:
    """Build ``cls`` from file -> flags -> environment. Errors name the source and field."""
    data: dict[str, Any] = {}
    if file:
        path = Path(file)
        try:
            loaded = yaml.safe_load(path.read_text()) or {}
        except (OSError, yaml.YAMLError) as exc:
            raise SettingsError(f"{path}: cannot read settings: {exc}") from None
        if not isinstance(loaded, dict):
            raise SettingsError(f"{path}: settings file must be a mapping")
        # a file may hold several services' sections: take ours if present
        data = loaded.get(cls.service, loaded) if isinstance(loaded.get(cls.service), dict) else loaded
    data = _merge(data, flags or {})
    try:
        return cls(**data)
    except ValidationError as exc:
        src = f"{file}" if file else "settings"
        lines = [f"{src}: {'.'.join(str(p) for p in e['loc'])}: {e['msg']}" for e in exc.errors()]
        raise SettingsError("\n".join(lines)) from None
