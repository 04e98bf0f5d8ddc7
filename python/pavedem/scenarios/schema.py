"""The scenario file: a pydantic model of every key, and the loader that reports every error before a run.

A scenario is a TOML file (see ``scenarios/*.toml`` in the repository, where every key is commented)::

    name = "pour-discs"
    seed = 1
    [engine]        dt_factor, gravity, thickness, threads, track_energy, ...
    [materials.X]   density
    [[contacts]]    pair, law ("pfc-linear" | "lammps-hooke"), stiffness, damping, friction, rolling friction
    [particles]     kind ("discs" | "clumps"), gradation, cut-off, database query
    [[geometry]]    kind = "box" | "wall" | a plug-in kind
    [[stages]]      kind = "fill" | "settle" | "run" | "move" | a plug-in kind
    [recorders]     walls / energy / contacts / bodies periods
    [outputs]       frames, snapshots, CSV size limit
    [[analyses]]    kind = "bed" | a plug-in kind
    [scaling]       what was scaled against the physical values and why (copied into the manifest)

:func:`load_scenario` reads a file, applies ``--set`` overrides and validates everything, including the
cross-checks of each plug-in and the database, and raises one :class:`ScenarioError` that lists every
problem as ``file: key.path = value: expected ...``.
"""

from __future__ import annotations

import copy
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, ValidationError, create_model, model_validator

from pavedem.dem.contact import ContactModel
from pavedem.errors import BadInputError
from pavedem.manifest import config_hash
from pavedem.scenarios.registry import AnalysisSpec, GeometrySpec, Problem, StageSpec, registry

__all__ = ["Scenario", "ScenarioError", "load_scenario", "parse_overrides", "scenario_from_dict"]


class ScenarioError(BadInputError):
    """A scenario that cannot run; ``problems`` holds one line per problem.

    Its message is one line (the error policy of the command line, ``docs/reliability.md``): the first
    problem, then ``(and N more: ... | ...)`` with the others. A ``ValueError`` (through
    :class:`~pavedem.errors.BadInputError`), exit 2 on the command line.
    """

    def __init__(self, problems: Sequence[str] | str) -> None:
        if isinstance(problems, str):  # one problem; also how a pickled error is rebuilt (from its message)
            problems = [problems]
        self.problems = [" ".join(str(p).split()) for p in problems] or ["the scenario is not valid"]
        first, rest = self.problems[0], self.problems[1:]
        super().__init__(f"{first} (and {len(rest)} more: {' | '.join(rest)})" if rest else first)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class EngineConfig(_Strict):
    """Engine settings; the time step is ``dt``, or ``dt_factor`` x the engine's critical estimate."""

    dt: float | None = Field(None, gt=0, description="time step [s]; default dt_factor x critical")
    dt_factor: float = Field(0.2, gt=0, le=1, description="time step as a fraction of the critical estimate")
    gravity: tuple[float, float] = Field((0.0, -9.81), description="gravity [m/s^2]")
    thickness: float = Field(1.0, gt=0, description="out-of-plane thickness of every body [m]")
    threads: int = Field(0, ge=0, le=1024, description="worker threads, 0 = all cores (results do not depend on it)")
    domain: tuple[float, float, float, float] | None = Field(None, description="xmin, xmax, ymin, ymax [m]")
    max_overlap: float = Field(
        0.5,
        gt=0,
        lt=1,
        description="runaway overlap: fraction of the smaller body's largest pebble (at walls: element) radius",
    )
    track_energy: bool = Field(True, description="account for dissipated energy (energy balance)")
    sort_every: int = Field(1000, ge=0, description="steps between spatial sorts of the bodies")


class MaterialConfig(_Strict):
    density: float | None = Field(None, gt=0, description="grain density [kg/m^3] (particles only)")


class ContactConfig(_Strict):
    """Contact law of one material pair, with the law named explicitly.

    ``pfc-linear``: PFC's linear / rrlinear model, dashpots by critical damping ratios (``damping_ratio``, or
    ``damping_n`` / ``damping_s``), the shear dashpot off while sliding. ``lammps-hooke``: LAMMPS
    ``gran/hooke/history``, mass-proportional damping rates ``gamma_n`` / ``gamma_t`` [1/s].
    """

    pair: tuple[str, str]
    law: Literal["pfc-linear", "lammps-hooke"]
    emod: float | None = Field(None, gt=0, description="effective modulus [Pa]")
    kratio: float | None = Field(None, gt=0, description="kn / ks")
    kn: float | None = Field(None, gt=0, description="normal stiffness [N/m]")
    ks: float | None = Field(None, ge=0, description="shear stiffness [N/m]")
    damping_ratio: float | None = Field(None, ge=0, lt=1, description="normal and shear critical damping ratio")
    damping_n: float | None = Field(None, ge=0, lt=1, description="normal critical damping ratio")
    damping_s: float | None = Field(None, ge=0, lt=1, description="shear critical damping ratio")
    gamma_n: float | None = Field(None, ge=0, description="normal damping rate [1/s]")
    gamma_t: float | None = Field(None, ge=0, description="shear damping rate [1/s]")
    friction: float = Field(0.0, ge=0, description="Coulomb friction coefficient")
    rolling_friction: float = Field(0.0, ge=0, description="rolling resistance coefficient mu_r")
    no_tension: bool = False

    @model_validator(mode="after")
    def _law_keys(self) -> ContactConfig:
        ratios = [k for k in ("damping_ratio", "damping_n", "damping_s") if getattr(self, k) is not None]
        rates = [k for k in ("gamma_n", "gamma_t") if getattr(self, k) is not None]
        if self.law == "pfc-linear" and rates:
            raise ValueError(f"{', '.join(rates)} belong to law 'lammps-hooke'; pfc-linear takes damping_ratio")
        if self.law == "lammps-hooke" and ratios:
            raise ValueError(f"{', '.join(ratios)} belong to law 'pfc-linear'; lammps-hooke takes gamma_n, gamma_t")
        if self.damping_ratio is not None and (self.damping_n is not None or self.damping_s is not None):
            raise ValueError("give damping_ratio or damping_n/damping_s, not both")
        if (self.kn is None) == (self.emod is None):
            raise ValueError("give the stiffness as emod (with kratio) or as kn (with ks), exactly one of them")
        return self

    def model(self) -> ContactModel:
        stiffness = dict(kn=self.kn, ks=self.ks) if self.kn is not None else dict(emod=self.emod, kratio=self.kratio)
        if self.law == "pfc-linear":
            dn = self.damping_ratio if self.damping_ratio is not None else (self.damping_n or 0.0)
            ds = self.damping_ratio if self.damping_ratio is not None else (self.damping_s or 0.0)
            damping: dict[str, Any] = dict(damping_n=dn, damping_s=ds, slip_cut=True)
        else:
            damping = dict(gamma_n=self.gamma_n or 0.0, gamma_t=self.gamma_t or 0.0)
        return ContactModel(
            **stiffness,
            **damping,
            friction=self.friction,
            rolling_friction=self.rolling_friction,
            no_tension=self.no_tension,
        )


class GradationTable(_Strict):
    name: str = "inline"
    sieves_mm: list[float]
    passing_pct: list[float]


class ParticlesConfig(_Strict):
    """What the fill stage generates: discs, or clumps drawn from the aggregate database."""

    kind: Literal["discs", "clumps"] = "discs"
    material: str = "aggregate"
    gradation: str | GradationTable = Field("5/8", description="built-in name, CSV path or inline table")
    cutoff_mm: float = Field(0.0, ge=0, description="sizes below this are left out (fines, mortar) [mm]")
    area_factor: float = Field(
        1.0,
        gt=0,
        le=1,
        description="nominal solid area over the circumscribed circle's, "
        "for a solid-area target; keep it equal for disc and clump runs (same sizes)",
    )
    database: str = Field("sample", description="'sample' (the built-in generated database) or a path")
    where: dict[str, str | list[str]] = Field(default_factory=dict, description="label filters, e.g. source")
    method: Literal["bubblepack", "edt"] = "bubblepack"
    class_match: bool = Field(True, description="draw each size's template from the size class containing it")


class RecorderConfig(_Strict):
    every: int | None = Field(None, gt=0, description="record every this many steps")
    period: float | None = Field(None, gt=0, description="record every this much simulation time [s]")

    @model_validator(mode="after")
    def _one(self) -> RecorderConfig:
        if self.every is not None and self.period is not None:
            raise ValueError("give every (steps) or period (seconds), not both")
        return self

    def steps(self, dt: float) -> int:
        if self.every is not None:
            return self.every
        return max(1, round((self.period or 1e-3) / dt))


class RecordersConfig(_Strict):
    walls: RecorderConfig | None = Field(default_factory=lambda: RecorderConfig(period=1e-3))
    energy: RecorderConfig | None = Field(default_factory=lambda: RecorderConfig(period=1e-3))
    contacts: RecorderConfig | None = Field(default_factory=lambda: RecorderConfig(period=1e-2))
    bodies: RecorderConfig | None = None


class OutputsConfig(_Strict):
    frames_period: float | None = Field(
        None, gt=0, description="ParaView frame every this much time [s]; default: one per stage end"
    )
    frames: bool = Field(True, description="write ParaView frames (VTU + .pvd)")
    snapshots: bool = Field(True, description="engine snapshot at every stage end (needed by --resume)")
    picture: bool = Field(True, description="PNG of the final state (particles, walls, force chains)")
    csv_max_rows: int = Field(20000, ge=0, description="also write a series as CSV when it has at most this many rows")


class Scenario(_Strict):
    """A validated scenario. Build it with :func:`load_scenario` or :func:`scenario_from_dict`."""

    name: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$", description="run name (letters, digits, . _ -)")
    description: str = ""
    seed: int = Field(0, ge=0, description="seed of every random choice")
    engine: EngineConfig = Field(default_factory=EngineConfig)
    materials: dict[str, MaterialConfig] = Field(default_factory=lambda: {"aggregate": MaterialConfig(density=2650.0)})
    contacts: list[ContactConfig] = Field(default_factory=list)
    particles: ParticlesConfig | None = None
    geometry: list[GeometrySpec] = Field(default_factory=list)
    stages: list[StageSpec] = Field(min_length=1)
    recorders: RecordersConfig = Field(default_factory=RecordersConfig)
    outputs: OutputsConfig = Field(default_factory=OutputsConfig)
    analyses: list[AnalysisSpec] = Field(default_factory=list)
    scaling: dict[str, str | float | int] = Field(
        default_factory=dict, description="what is scaled against the physical values, and why"
    )
    #: Folder the file was read from: relative paths (database, gradation CSV) are resolved against it.
    base_dir: Path = Field(default=Path("."), exclude=True)

    def resolved(self) -> dict[str, Any]:
        """The fully resolved scenario (defaults filled in) as JSON-ready data."""
        return self.model_dump(mode="json")

    def hash(self) -> str:
        """SHA-256 of the resolved scenario, without the thread count (results do not depend on it)."""
        data = self.resolved()
        data["engine"].pop("threads", None)
        return config_hash(data)

    def contact_models(self) -> dict[tuple[str, str], ContactModel]:
        return {c.pair: c.model() for c in self.contacts}

    def density(self, material: str) -> float:
        m = self.materials.get(material)
        if m is None or m.density is None:
            raise ScenarioError([f"materials.{material}.density: missing; expected the grain density [kg/m^3]"])
        return float(m.density)

    def stage_label(self, index: int) -> str:
        return self.stages[index].label(index)

    def resolve_path(self, value: str | Path) -> Path:
        p = Path(value).expanduser()
        return p if p.is_absolute() else (self.base_dir / p)


_MODEL_CACHE: dict[tuple, type[Scenario]] = {}


def _scenario_model() -> type[Scenario]:
    """Scenario with geometry, stages and analyses as discriminated unions of the registered kinds."""
    families = {f: registry(f) for f in ("geometry", "stages", "analyses")}
    key = tuple((f, tuple(sorted(k))) for f, k in families.items())
    if key not in _MODEL_CACHE:
        fields: dict[str, Any] = {}
        for family, kinds in families.items():
            classes = tuple(kinds.values())
            item = classes[0] if len(classes) == 1 else Annotated[Union[classes], Field(discriminator="kind")]  # noqa: UP007 (a runtime tuple)
            default = Field(min_length=1) if family == "stages" else Field(default_factory=list)
            fields[family] = (list[item], default)  # type: ignore[valid-type]  # a union built at run time
        _MODEL_CACHE[key] = create_model("Scenario", __base__=Scenario, **fields)
    return _MODEL_CACHE[key]


# ------------------------------------------------------------------------------------------ errors


def _key_path(loc: Sequence[Any]) -> str:
    """``('stages', 1, 'lift', 'lift_speed')`` -> ``stages[1].lift_speed`` (the union tag is dropped)."""
    out = ""
    skip_tag = False
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
            skip_tag = True
            continue
        if skip_tag:
            skip_tag = False
            if out.split("[")[0] in ("geometry", "stages", "analyses") and out.count("[") == 1 and "." not in out:
                continue  # the discriminator tag pydantic puts after the index
        out += f".{part}" if out else str(part)
    return out


def _unit(description: str | None) -> str:
    m = re.search(r"\[([^\]]+)\]", description or "")
    return f" {m.group(1)}" if m else ""


def _field_description(model: type[BaseModel] | None, loc: Sequence[Any]) -> str | None:
    """The description of the field at ``loc`` (for its unit), walking nested models."""
    field = None
    for part in loc:
        if model is None:
            return None
        if isinstance(part, int):
            continue
        fields = getattr(model, "model_fields", {})
        if part not in fields:
            # a union tag: the registered class of that kind
            for fam in ("geometry", "stages", "analyses"):
                if part in registry(fam):
                    model = registry(fam)[part]
                    break
            else:
                return None
            continue
        field = fields[part]
        ann = field.annotation
        model = ann if isinstance(ann, type) and issubclass(ann, BaseModel) else _first_model(ann)
    return field.description if field is not None else None


def _first_model(annotation: Any) -> type[BaseModel] | None:
    for arg in getattr(annotation, "__args__", ()) or ():
        if isinstance(arg, type) and issubclass(arg, BaseModel):
            return arg
        inner = _first_model(arg)
        if inner is not None:
            return inner
    return None


def _expected(err: Mapping[str, Any], unit: str) -> str:
    kind, ctx = err["type"], err.get("ctx") or {}
    ops = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}
    if kind in ops:
        bound = next(iter(ctx.values()))
        return f"expected {ops[kind]} {bound}{unit}"
    if kind == "extra_forbidden":
        return "unknown key; remove it or check its spelling"
    if kind == "missing":
        return f"missing; expected a value{unit}"
    if kind == "union_tag_invalid":
        return f"unknown kind; expected one of {ctx.get('expected_tags')}"
    if kind == "union_tag_not_found":
        return f"no kind given; expected kind = one of {ctx.get('expected_tags', 'the registered kinds')}"
    if kind == "literal_error":
        return f"expected {ctx.get('expected')}"
    if kind == "string_pattern_mismatch":
        return "expected letters, digits and . _ - only"
    msg = str(err["msg"])
    msg = re.sub(r"^Value error, ", "", msg)
    msg = msg[0].lower() + msg[1:] if msg else msg
    return (
        msg
        if msg.startswith("expected")
        else f"expected: {msg}"
        if kind.endswith("_type") or kind.endswith("_parsing")
        else msg
    )


def _format_value(value: Any) -> str:
    if isinstance(value, dict):
        return "{...}"
    text = repr(value) if isinstance(value, str) else str(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _format_errors(source: str, exc: ValidationError, model: type[Scenario]) -> list[str]:
    lines = []
    for err in exc.errors(include_url=False):
        loc = [p for p in err["loc"] if not (isinstance(p, str) and p.startswith("function-"))]
        path = _key_path(loc) or "(top level)"
        unit = _unit(_field_description(model, loc))
        if err["type"] in ("union_tag_invalid", "union_tag_not_found"):
            tag = (err.get("ctx") or {}).get("tag")
            lines.append(f"{source}: {path}.kind = {_format_value(tag)}: {_expected(err, unit)}")
        elif err["type"] == "missing":
            lines.append(f"{source}: {path}: {_expected(err, unit)}")
        else:
            lines.append(f"{source}: {path} = {_format_value(err.get('input'))}: {_expected(err, unit)}")
    return lines


# ------------------------------------------------------------------------------------------ overrides

_SEGMENT = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)")


def parse_overrides(items: Sequence[str]) -> list[tuple[list[Any], Any]]:
    """``["stages[1].lift_speed=0.05", "particles.kind=clumps"]`` -> key paths and TOML-parsed values."""
    out = []
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise ScenarioError([f"--set {item!r}: expected key.path=value, e.g. --set particles.kind=clumps"])
        path: list[Any] = []
        for seg in key.strip().split("."):
            m = _SEGMENT.fullmatch(seg)
            if not m:
                raise ScenarioError(
                    [f"--set {item!r}: {seg!r} is not a key; expected names and [index], e.g. stages[1].time"]
                )
            path.append(m.group(1))
            path.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
        try:
            value = tomllib.loads(f"v = {raw.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw.strip()  # a bare word: a string
        out.append((path, value))
    return out


def _apply_overrides(data: dict, overrides: Sequence[tuple[list[Any], Any]], source: str) -> dict:
    data = copy.deepcopy(data)
    for path, value in overrides:
        node: Any = data
        for k, part in enumerate(path[:-1]):
            nxt = path[k + 1]
            if isinstance(part, int):
                if not isinstance(node, list) or part >= len(node):
                    raise ScenarioError(
                        [
                            f"{source}: --set {_key_path(path)}: no item [{part}] (the list has "
                            f"{len(node) if isinstance(node, list) else 0})"
                        ]
                    )
                node = node[part]
            else:
                if not isinstance(node, dict):
                    raise ScenarioError([f"{source}: --set {_key_path(path)}: {part!r} is not inside a table"])
                node = node.setdefault(part, [] if isinstance(nxt, int) else {})
        last = path[-1]
        if isinstance(last, int):
            if not isinstance(node, list) or last >= len(node):
                raise ScenarioError([f"{source}: --set {_key_path(path)}: no item [{last}]"])
        elif not isinstance(node, dict):
            raise ScenarioError([f"{source}: --set {_key_path(path)}: not inside a table"])
        node[last] = value
    return data


# ------------------------------------------------------------------------------------------ loading


def scenario_from_dict(
    data: Mapping[str, Any],
    source: str = "<scenario>",
    base_dir: Path | None = None,
    overrides: Sequence[str] = (),
    check: bool = True,
) -> Scenario:
    """Validate a scenario given as data (as read from TOML); raises :class:`ScenarioError` listing every problem."""
    data = _apply_overrides(dict(data), parse_overrides(overrides), source)
    model = _scenario_model()
    not_finite = _non_finite(data)
    problems = [f"{source}: {path} = {value}: expected a finite number (not inf or nan)" for path, value in not_finite]
    try:
        scenario = model.model_validate({**data, "base_dir": base_dir or Path(".")})
    except ValidationError as exc:
        seen = tuple(f"{source}: {path} =" for path, _ in not_finite)  # already reported as not finite
        problems += [p for p in _format_errors(source, exc, model) if not p.startswith(seen)]
    if problems:
        raise ScenarioError(problems) from None
    if check:
        problems = preflight(scenario, source)
        if problems:
            raise ScenarioError(problems)
    return scenario


def _non_finite(node: Any, path: str = "") -> list[tuple[str, float]]:
    """The key paths (``contacts[0].emod``) and values of every infinite or NaN number in the data.

    No scenario value may be infinite or NaN: a bound such as ``gt=0`` lets ``inf`` through, and an engine
    input of ``inf`` (a modulus, a time) gives a run that fails or hangs far from its cause.
    """
    if isinstance(node, float) and not math.isfinite(node):
        return [(path or "(top level)", node)]
    out: list[tuple[str, float]] = []
    if isinstance(node, Mapping):
        for k, v in node.items():
            out += _non_finite(v, f"{path}.{k}" if path else str(k))
    elif isinstance(node, (list, tuple)):
        for k, v in enumerate(node):
            out += _non_finite(v, f"{path}[{k}]")
    return out


def load_scenario(path: str | Path, overrides: Sequence[str] = (), check: bool = True) -> Scenario:
    """Read, override and validate a scenario file (every error before anything runs).

    Parameters
    ----------
    path : str or Path
        The TOML file.
    overrides : sequence of str
        ``key.path=value`` items (values in TOML syntax; a bare word is a string), applied before validation.
    check : bool
        Also run the cross-checks (plug-ins, contacts, database); ``False`` only validates the keys.
    """
    path = Path(path)
    source = path.name
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError([f"{path}: no such file; give the path of a scenario .toml file"]) from None
    except IsADirectoryError:
        raise ScenarioError([f"{path}: is a folder; give a scenario .toml file"]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError([f"{path}: cannot read ({exc}); give a readable UTF-8 TOML file"]) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError([f"{source}: not valid TOML: {exc}"]) from None
    return scenario_from_dict(data, source, path.resolve().parent, overrides, check)


def preflight(scenario: Scenario, source: str = "<scenario>") -> list[str]:
    """Every cross-check: contact laws for the materials that meet, the particle source, each plug-in's own."""
    problems: list[str] = []

    def add(prefix: str, items: list[Problem]) -> None:
        for p in items:
            key = f"{prefix}.{p.key}" if prefix and p.key else (prefix or p.key)
            problems.append(f"{source}: {key} = {_format_value(p.value)}: {p.expected}")

    pairs = {frozenset(c.pair) for c in scenario.contacts}
    for k, c in enumerate(scenario.contacts):
        for m in c.pair:
            if m not in scenario.materials and not any(getattr(g, "material", None) == m for g in scenario.geometry):
                add(f"contacts[{k}].pair", [Problem("", m, "a material named in [materials] or by a wall")])
    particles = scenario.particles
    needs_particles = any(getattr(s, "kind", "") == "fill" for s in scenario.stages)
    if needs_particles and particles is None:
        add("particles", [Problem("", None, "a [particles] table for the fill stage")])
    if particles is not None:
        pm = particles.material
        if pm not in scenario.materials or scenario.materials[pm].density is None:
            add("particles.material", [Problem("", pm, "a material with a density in [materials]")])
        if frozenset((pm,)) not in pairs:
            add("contacts", [Problem("", f"[{pm}, {pm}]", f"a [[contacts]] entry for the pair ({pm}, {pm})")])
        wall_mats = {getattr(g, "material", "wall") for g in scenario.geometry}
        for wm in sorted(m for m in wall_mats if m):
            if frozenset((pm, wm)) not in pairs:
                add("contacts", [Problem("", f"[{pm}, {wm}]", f"a [[contacts]] entry for the pair ({pm}, {wm})")])
        from pavedem.scenarios.particles import particle_problems

        add("particles", particle_problems(scenario))
    for family in ("geometry", "stages", "analyses"):
        for k, item in enumerate(getattr(scenario, family)):
            add(f"{family}[{k}]", item.check(scenario))
    for k, stage in enumerate(scenario.stages):
        add(f"stages[{k}]", _count_problems(scenario, stage))
    return problems


#: Most particles one fill may place. The engine keeps every body, element and contact in memory: about
#: 0.5 kB per disc before any contact (measured with 200,000 discs), several times that per clump (one
#: entry per element) and more once the contacts form, so the limit needs 5 GB or more -- beyond a 2D run
#: on one machine. A larger count is almost always a typo (``1e20``) or a unit slip.
MAX_PARTICLES = 10_000_000

#: Most time steps one stage may ask for. The engine advances one free disc about 1.4 million steps per CPU
#: second (measured, one thread), so 1e10 steps take two hours for a single disc and far longer for a bed.
MAX_STEPS = 10_000_000_000


def _count_problems(scenario: Scenario, stage: StageSpec) -> list[Problem]:
    """A stage's particle count (given, or at least what its solid area needs) over :data:`MAX_PARTICLES`,
    or its step count over :data:`MAX_STEPS`."""
    problems = []
    count = getattr(stage, "count", None)
    why = "the engine keeps every body in memory, about 0.5 kB per disc and more per clump"
    if isinstance(count, int) and count > MAX_PARTICLES:
        problems.append(Problem("count", count, f"expected at most {MAX_PARTICLES:,} particles ({why})"))
    target_area = getattr(stage, "target_area", None)
    area = target_area() if callable(target_area) else None
    if isinstance(area, float) and scenario.particles is not None:
        from pavedem.scenarios.particles import gradation_of

        try:
            d_max = max(gradation_of(scenario).sieves_mm) * 1e-3
        except (ValueError, OSError):  # reported by the particle checks
            d_max = None
        if d_max is not None and d_max > 0:
            at_least = area / (math.pi / 4 * d_max**2)  # every grain at most the largest sieve size
            if at_least > MAX_PARTICLES:
                key = "solid_area_m2" if getattr(stage, "solid_area_m2", None) is not None else "bed_height"
                problems.append(
                    Problem(
                        key,
                        getattr(stage, key),
                        f"a solid area needing at least {at_least:.3g} particles of the largest sieve size; "
                        f"expected at most {MAX_PARTICLES:,} particles ({why})",
                    )
                )
    steps = getattr(stage, "steps", None)
    if isinstance(steps, int) and steps > MAX_STEPS:
        problems.append(
            Problem(
                "steps",
                steps,
                f"expected at most {MAX_STEPS:.0e} time steps (one free disc runs about 1.4 million steps per CPU "
                "second, so more would take days)",
            )
        )
    return problems
