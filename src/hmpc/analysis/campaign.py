"""Campaign specifications: scenarios x configuration variants x seeds.

A campaign is a TOML file (or a built-in name, from ``hmpc/campaigns/*.toml``)::

    [campaign]
    name = "thesis-4.6.1"               # required; letters, digits, '.', '_', '-'
    description = "..."                 # optional
    scenarios = ["thesis-4.6.1"]        # built-in names or files (relative to this file)
    seeds = { start = 1001, count = 100 }  # the evaluation seeds; or a list: [1, 2, 5]
    tuning_seeds = [1, 2]               # required: the seeds tuning used ([] if none;
                                        # ranges too: [1, { start = 301, count = 45 }]),
    tuning_note = "..."                 # disjoint from seeds; what was tuned on them
    overrides = { duration_s = 1500.0 } # optional, applied to every run before a variant's
    curve_interval_s = 10.0             # error curves are stored on this time grid, s

    [[variants]]                        # at least one; names unique
    name = "hierarchical"
    description = "..."                 # optional
    overrides = { "controller.name" = "hierarchical" }

    [[variants]]
    name = "myopic"
    overrides = { "controller.name" = "myopic" }

    [report]                            # optional
    baseline = "hierarchical"           # paired differences are variant - baseline
    bootstrap_resamples = 10000         # (default: the first variant; 10000; seed 0)
    bootstrap_seed = 0

Override keys are scenario fields as dotted paths (``"controller.name"``, ``"sensor.
range_sigma_frac"``, ``duration_s``).  A nested table (``{ controller = { k_v = 2.0 } }``,
or TOML's unquoted ``controller.k_v = 2.0``) is the same as its dotted keys: it changes
those fields and leaves the rest of the section alone.  Lists (``uavs``, ``no_fly_zones``)
are replaced whole.  ``seed`` cannot be overridden: it is the campaign's third axis.

Held-out by construction (issue 31, item 5): ``seeds`` are the *evaluation* seeds, the
runs; ``tuning_seeds`` names the seeds on which the configuration (the scenarios' and the
variants' parameters beyond the thesis's) was chosen or judged, and must not share a seed
with them.  Nothing runs on the tuning seeds; ``hmpc report`` prints both, so a figure
quoted from a report is one on seeds that tuning never saw.

Every (scenario, variant, seed) run is resolved here, before anything runs, into a
:class:`RunTask` holding the fully resolved scenario; its ``run_id`` is a hash of the
scenario name, the variant, the seed and that resolved scenario, so a result stays attached
to exactly the configuration that produced it.
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from hmpc.config.load import load_scenario
from hmpc.config.scenario import Scenario
from hmpc.core.schema import KEEP_ALL, ScenarioError, format_validation_error

_NAME = r"^[A-Za-z0-9][A-Za-z0-9._-]*$"
Name = Annotated[str, Field(pattern=_NAME, max_length=100)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class SeedRange(_Model):
    """Seeds ``start, start + 1, ..., start + count - 1``."""

    start: int = Field(1, ge=0, description="first seed")
    count: int = Field(ge=1, description="number of seeds")


class CampaignSection(_Model):
    """The ``[campaign]`` table."""

    name: Name = Field(description="campaign name; the default output is runs/campaigns/<name>")
    description: str = ""
    scenarios: list[str] = Field(min_length=1, description="built-in names or scenario files")
    seeds: SeedRange | list[Annotated[int, Field(ge=0)]] = Field(
        description="the evaluation seeds, the campaign's runs: {start, count} or a list"
    )
    tuning_seeds: SeedRange | list[Annotated[int, Field(ge=0)] | SeedRange] = Field(
        description=(
            "the seeds the configuration was tuned or judged on ({start, count}, or a list "
            "of seeds and {start, count} ranges; [] if none): declared, never run, and "
            "disjoint from seeds"
        )
    )
    tuning_note: str = Field("", description="what was tuned on tuning_seeds, and where")
    overrides: dict[str, Any] = Field(
        default_factory=dict, description="scenario fields set in every run (dotted paths)"
    )
    curve_interval_s: float = Field(
        10.0, gt=0, description="error curves are stored on a grid of this step, s"
    )


class Variant(_Model):
    """One configuration: a ``[[variants]]`` entry."""

    name: Name
    description: str = ""
    overrides: dict[str, Any] = Field(
        default_factory=dict, description="scenario fields of this variant (dotted paths)"
    )


class ReportSection(_Model):
    """The ``[report]`` table: how ``hmpc report`` compares the variants."""

    baseline: str | None = Field(
        None, description="paired differences are variant - baseline (default: first variant)"
    )
    bootstrap_resamples: int = Field(10000, ge=100, description="bootstrap resamples")
    bootstrap_seed: int = Field(0, ge=0, description="seed of the bootstrap's Generator")


class CampaignSpec(_Model):
    """A validated campaign specification."""

    campaign: CampaignSection
    variants: list[Variant] = Field(min_length=1)
    report: ReportSection = Field(default_factory=ReportSection)

    @model_validator(mode="after")
    def _consistent(self) -> CampaignSpec:
        names = [v.name for v in self.variants]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"variants: duplicate name {dup[0]!r}")
        if self.report.baseline is not None and self.report.baseline not in names:
            raise ValueError(
                f"report.baseline: {self.report.baseline!r} is not a variant ({', '.join(names)})"
            )
        seeds = self.seed_list()
        if len(set(seeds)) != len(seeds):
            raise ValueError("campaign.seeds: duplicate seeds")
        shared = sorted(set(seeds) & set(self.tuning_seed_list()))
        if shared:
            few = ", ".join(map(str, shared[:5])) + (", ..." if len(shared) > 5 else "")
            raise ValueError(
                f"campaign.tuning_seeds: {len(shared)} seed(s) ({few}) are also evaluation "
                "seeds (campaign.seeds): evaluate on seeds that tuning never saw"
            )
        return self

    def seed_list(self) -> list[int]:
        """The campaign's (evaluation) seeds, in order."""
        return _seeds(self.campaign.seeds)

    def tuning_seed_list(self) -> list[int]:
        """The declared tuning seeds, in order (never run)."""
        return _seeds(self.campaign.tuning_seeds)

    @property
    def baseline(self) -> str:
        """The variant that paired differences are taken against."""
        return self.report.baseline or self.variants[0].name


def _seeds(s: SeedRange | list[int] | list[int | SeedRange]) -> list[int]:
    """The seeds of a range, or of a list of seeds and ranges (in order, without repeats)."""
    items = [s] if isinstance(s, SeedRange) else list(s)
    out: list[int] = []
    for item in items:
        out += (list(range(item.start, item.start + item.count))
                if isinstance(item, SeedRange) else [int(item)])
    return list(dict.fromkeys(out))


@dataclass(frozen=True)
class RunTask:
    """One run of a campaign, ready to be shipped to a worker.

    Attributes
    ----------
    run_id : str
        Stable id: hash of scenario name, variant, seed and the resolved scenario.
    campaign, scenario, variant : str
        Campaign name, base scenario name, variant name.
    seed : int
        The master seed of the run.
    overrides : dict
        The dotted overrides applied (campaign's, then the variant's).
    scenario_json : dict
        The fully resolved scenario (``Scenario.model_dump(mode="json")``), seed included.
    curve_interval_s : float, s
        Grid step of the stored error curves.
    extra : callable, optional
        ``extra(scenario, result) -> dict``, called on the worker after a run that
        succeeded; its columns join the run's row (a campaign's own per-run figures, e.g.
        the safety benchmark's intrusion oracle).  A module-level function, so it pickles.
    """

    run_id: str
    campaign: str
    scenario: str
    variant: str
    seed: int
    overrides: dict[str, Any]
    scenario_json: dict[str, Any]
    curve_interval_s: float
    extra: Callable[[Any, Any], dict[str, Any]] | None = None


@dataclass(frozen=True)
class Campaign:
    """A campaign spec with every run resolved."""

    spec: CampaignSpec
    source: str
    text: str
    #: Resolved scenario per (scenario name, variant name), with the base scenario's seed.
    configs: dict[tuple[str, str], Scenario] = field(repr=False)
    tasks: list[RunTask] = field(repr=False)

    @property
    def name(self) -> str:
        """The campaign's name."""
        return self.spec.campaign.name

    @property
    def scenario_names(self) -> list[str]:
        """Base scenario names, in spec order."""
        return list(dict.fromkeys(s for s, _ in self.configs))

    @property
    def variant_names(self) -> list[str]:
        """Variant names, in spec order."""
        return [v.name for v in self.spec.variants]


def builtin_campaigns() -> list[str]:
    """Names of the built-in campaigns."""
    root = resources.files("hmpc") / "campaigns"
    return sorted(p.name.removesuffix(".toml") for p in root.iterdir() if p.name.endswith(".toml"))


def _read_spec(spec: str | Path) -> tuple[str, Path, str]:
    """(TOML text, directory that relative scenario paths start from, source label)."""
    s = str(spec)
    if s in builtin_campaigns():
        text = (resources.files("hmpc") / "campaigns" / f"{s}.toml").read_text(encoding="utf-8")
        return text, Path.cwd(), s
    path = Path(s)
    if not path.is_file():
        raise ScenarioError(
            f"{s}: no such file, and not a built-in campaign "
            f"(built-ins: {', '.join(builtin_campaigns())})"
        )
    try:
        return path.read_text(encoding="utf-8"), path.resolve().parent, s
    except (OSError, UnicodeDecodeError) as err:
        raise ScenarioError(f"{s}: cannot read file ({err})") from None


def parse_spec(data: dict[str, Any], source: str = "campaign") -> CampaignSpec:
    """Validate a mapping into a :class:`CampaignSpec`; :class:`ScenarioError` if invalid."""
    try:
        return CampaignSpec.model_validate(data)
    except ValidationError as err:
        raise ScenarioError(format_validation_error(err, source)) from None


def flatten_overrides(overrides: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested tables to dotted keys: ``{"a": {"b": 1}}`` -> ``{"a.b": 1}``; lists kept."""
    out: dict[str, Any] = {}
    for key, value in overrides.items():
        path = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten_overrides(value, prefix=f"{path}."))
        else:
            out[path] = value
    return out


def _check_paths(base: dict[str, Any], overrides: dict[str, Any], where: str) -> None:
    for key in overrides:
        if key == "seed":
            raise ScenarioError(f"{where}: seed: the seed is set by campaign.seeds")
        node: Any = base
        *parents, _ = key.split(".")
        for k, p in enumerate(parents):
            if not isinstance(node, dict) or p not in node:
                bad = ".".join(parents[: k + 1])
                raise ScenarioError(f"{where}: {key}: {bad!r} is not a scenario section")
            node = node[p]
        if not isinstance(node, dict):
            raise ScenarioError(f"{where}: {key}: {'.'.join(parents)!r} is not a section")


def run_id(scenario: str, variant: str, seed: int, scenario_json: dict[str, Any]) -> str:
    """Stable id of one run (20 hex digits of a SHA-256)."""
    blob = json.dumps(
        {"scenario": scenario, "variant": variant, "seed": seed, "resolved": scenario_json},
        sort_keys=True, separators=(",", ":"),
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


def load_campaign(spec: str | Path) -> Campaign:
    """Load and resolve a campaign from a TOML file or a built-in name.

    Raises
    ------
    ScenarioError
        Unreadable or invalid spec, a scenario that cannot be loaded, or an override that
        does not validate; the message names the field.
    """
    text, base_dir, source = _read_spec(spec)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{source}: invalid TOML: {err}") from None
    return resolve(parse_spec(data, source), source=source, text=text, base_dir=base_dir)


def resolve(
    spec: CampaignSpec, *, source: str = "campaign", text: str = "", base_dir: Path | None = None
) -> Campaign:
    """Every (scenario, variant, seed) of ``spec`` as a :class:`RunTask`.

    Seeds are the outermost loop, so an interrupted campaign is left with complete pairs.
    Relative scenario paths start from ``base_dir`` (default: the working directory).
    """
    base_dir = Path.cwd() if base_dir is None else base_dir
    common = flatten_overrides(spec.campaign.overrides)
    configs: dict[tuple[str, str], Scenario] = {}
    merged: dict[str, dict[str, Any]] = {}
    for k, entry in enumerate(spec.campaign.scenarios):
        where = f"{source}: campaign.scenarios[{k}]"
        path = Path(entry)
        target = entry if path.is_absolute() or not (base_dir / path).is_file() else base_dir / path
        try:
            base = load_scenario(target)
        except ScenarioError as err:
            raise ScenarioError(f"{where}: {err}") from None
        if any(s == base.name for s, _ in configs):
            raise ScenarioError(f"{where}: duplicate scenario name {base.name!r}")
        dump = base.model_dump(mode="json", context=KEEP_ALL)
        _check_paths(dump, common, f"{source}: campaign.overrides")
        for j, v in enumerate(spec.variants):
            where_v = f"{source}: variants[{j}] ({v.name}).overrides"
            ov = {**common, **flatten_overrides(v.overrides)}
            _check_paths(dump, ov, where_v)
            try:
                configs[(base.name, v.name)] = base.with_overrides(**ov)
            except ScenarioError as err:
                raise ScenarioError(f"{where_v}: {err}") from None
            merged[v.name] = ov
    tasks = []
    for seed in spec.seed_list():
        for (scn_name, var_name), scn in configs.items():
            resolved = scn.model_copy(update={"seed": seed}).model_dump(mode="json")
            tasks.append(
                RunTask(
                    run_id=run_id(scn_name, var_name, seed, resolved),
                    campaign=spec.campaign.name, scenario=scn_name, variant=var_name,
                    seed=seed, overrides=merged[var_name], scenario_json=resolved,
                    curve_interval_s=spec.campaign.curve_interval_s,
                )
            )
    return Campaign(spec=spec, source=source, text=text, configs=configs, tasks=tasks)
