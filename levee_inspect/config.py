"""Layered configuration: code defaults < -c FILE (repeatable, in order) < --set stage.key=value.

A config file holds values only: one top-level key per stage id of the pipeline, each a
mapping of that stage's settings. Each stage type declares a pydantic model (extra='forbid')
with typed defaults; this module merges the layers, remembers which file set each value,
and turns every problem into a one-line ConfigError naming the file, the key and what is
allowed.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from levee_inspect.errors import ConfigError
from levee_inspect.yamlio import read_mapping, read_yaml, validation_error


class StageConfig(BaseModel):
    """Base class of every stage's config: typed, defaults in code, unknown keys are errors."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)

    def check_across(self, stages: dict[str, StageConfig]) -> tuple[str, str, str] | None:
        """A setting of this slice that another stage's slice must support (stages: stage id -> its validated
        config, this one included): (key, problem, fix) when it does not, else None. Called by resolve_config."""
        return None


def canonical_json(obj: Any) -> str:
    """Deterministic JSON (sorted keys, no whitespace) used for hashing."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True, default=str)


def sha256_json(obj: Any) -> str:
    return hashlib.sha256(canonical_json(obj).encode()).hexdigest()


def load_yaml(path: str | Path) -> Any:
    """Safe-load one YAML file (a config or a pipeline); errors name the file (yamlio.read_yaml)."""
    return read_yaml(path, what="file", missing_hint="check the path given with -c / --pipeline")


def parse_set(expr: str) -> tuple[str, str, Any]:
    """'stage.key=value' -> (stage, key, value parsed as YAML scalar/list)."""
    if "=" not in expr:
        raise ConfigError(f"--set {expr!r}: expected stage.key=value")
    lhs, rhs = expr.split("=", 1)
    if "." not in lhs:
        raise ConfigError(f"--set {expr!r}: expected stage.key=value (the stage id is missing)")
    stage, key = lhs.split(".", 1)
    try:
        value = yaml.safe_load(rhs) if rhs.strip() != "" else ""
    except yaml.YAMLError:
        value = rhs
    return stage.strip(), key.strip(), value


@dataclass
class ResolvedConfig:
    """Per stage id: the validated config object and the source of every explicit value."""

    stages: dict[str, StageConfig]
    sources: dict[str, dict[str, str]] = field(default_factory=dict)
    files: list[str] = field(default_factory=list)

    def slice(self, stage_id: str) -> dict:
        return self.stages[stage_id].model_dump(mode="json")

    def as_dict(self) -> dict:
        return {sid: self.slice(sid) for sid in self.stages}

    def digest(self) -> str:
        return sha256_json(self.as_dict())


def resolve_config(
    stage_types: dict[str, type[StageConfig]],
    files: list[str | Path] = (),
    sets: list[str] = (),
    pipeline_name: str = "pipeline",
) -> ResolvedConfig:
    """Merge defaults, files and --set overrides for the stage ids in `stage_types`
    (stage id -> config class) and validate each slice."""
    raw: dict[str, dict[str, Any]] = {sid: {} for sid in stage_types}
    sources: dict[str, dict[str, str]] = {sid: {} for sid in stage_types}
    allowed_ids = ", ".join(sorted(stage_types))

    def put(origin: str, sid: Any, values: Any) -> None:
        if sid not in stage_types:
            raise ConfigError(f"{sid}: unknown stage", path=origin,
                              hint=f"pipeline {pipeline_name} has: {allowed_ids}")
        if values is None:
            return
        if not isinstance(values, dict):
            raise ConfigError(f"{sid}: expected a mapping of settings, got {type(values).__name__}", path=origin)
        fields = stage_types[sid].model_fields
        for key, val in values.items():
            if key not in fields:
                allowed = ", ".join(sorted(fields)) or "(no settings)"
                raise ConfigError(f"{sid}.{key}: unknown key", path=origin, hint=f"allowed: {allowed}")
            raw[sid][key] = val
            sources[sid][key] = origin

    for f in files:
        data = read_mapping(f, what="config file", missing_hint="check the path given with -c",
                            mapping_hint="one top-level key per stage id, each a mapping of settings")
        for sid, values in data.items():
            put(str(f), sid, values)
    for expr in sets:
        sid, key, val = parse_set(expr)
        put(f"--set {expr}", sid, {key: val})

    stages: dict[str, StageConfig] = {}
    for sid, cls in stage_types.items():
        try:
            stages[sid] = cls(**raw[sid])
        except ValidationError as exc:
            loc = exc.errors()[0].get("loc", ())
            origin = sources[sid].get(str(loc[0]) if loc else "", "defaults")
            raise validation_error(exc, cls, raw[sid], path=origin, prefix=sid) from None
    for sid, cfg in stages.items():  # settings one stage needs from another (e.g. align.time_offset: pose)
        problem = cfg.check_across(stages)
        if problem is not None:
            key, what, fix = problem
            raise ConfigError(f"{sid}.{key}: {what}", path=sources[sid].get(key, "defaults"), hint=fix)
    return ResolvedConfig(stages=stages, sources=sources, files=[str(f) for f in files])
