"""Banks of optimal rises for a subject's own body, built once and kept by body.

A subjects table (CSV ``subject, height_m, mass_kg, sex``, :func:`read_subjects`) gives each
recorded subject a body (:meth:`squatsim.physics.body.BodyModel.from_anthropometry`). For a body,
:func:`body_bank` returns a :class:`comtraj.SimulationBank` of optimal rises at omegas drawn from
U(0, 1), solved by :func:`squatsim.optimal.reference.solve_bank` on that body in the well-posed
task and
observed like the lab (:func:`squatsim.optimal.reference.bank_from_solutions`), the bank
``squatsim optimal bank --height H --mass M --sex S`` makes. Banks are kept in a cache
folder under a key of everything that makes them (:func:`bank_config`: the body, the task, the
solver's settings and starts, the bank's size, seed and observation); a second call with the same
key reads the bank back instead of solving it. Each entry is a folder ``CACHE/KEY/`` with the
solver's ``solutions/`` (so an interrupted build resumes), ``bank.npz`` (written atomically, last)
and ``body-bank.json`` (the configuration the key is a hash of).
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

from comtraj import RISE_END, RISE_ONSET
from plumbing.files import write_json_atomic
from squatsim.optimal.compile_cache import user_cache
from squatsim.optimal.nlp import ANCHOR_OMEGAS, OptimalConfig
from squatsim.physics.body import DE_LEVA, BodyModel
from squatsim.physics.noise import MotorNoise
from squatsim.physics.task import WELL_POSED_PHYSICS, WELL_POSED_TASK

#: columns a subjects table must have
SUBJECT_COLUMNS = ("subject", "height_m", "mass_kg", "sex")
#: plausible adult statures (m) and masses (kg); a value outside is taken for a typo or a unit slip
HEIGHT_RANGE = (1.0, 2.3)
MASS_RANGE = (30.0, 200.0)
#: format of ``body-bank.json``; a change of it changes every key (2: the experiment, push gain
#: and motor noise)
CACHE_VERSION = 2
#: the packages whose code makes a bank (the body, physics, task, solver, observation): a change
#: to any of their source files changes every key, so no bank of older code is read back
BANK_CODE = ("squatsim.physics", "squatsim.optimal", "comtraj")


class SubjectsTableError(ValueError):
    """A subjects table that cannot be read; the message names the file, row and field."""


@dataclass(frozen=True)
class SubjectBody:
    """One row of a subjects table."""

    subject: str
    height: float
    mass: float
    sex: str

    def body(self) -> BodyModel:
        return BodyModel.from_anthropometry(self.height, self.mass, self.sex)


def read_subjects(path: str | Path) -> dict[str, SubjectBody]:
    """The subjects table at ``path`` (CSV with columns :data:`SUBJECT_COLUMNS`, others ignored),
    by subject name; :class:`SubjectsTableError` names the file, row, field and problem."""
    path = Path(path)
    try:
        fh = path.open(newline="")
    except OSError as exc:
        raise SubjectsTableError(f"{path}: cannot read the subjects table "
                                 f"({exc.strerror})") from None
    with fh:
        reader = csv.DictReader(fh)
        columns = [c.strip() for c in reader.fieldnames or ()]
        missing = [c for c in SUBJECT_COLUMNS if c not in columns]
        if missing:
            raise SubjectsTableError(f"{path}: missing column(s) {', '.join(missing)} (a subjects "
                                     f"table needs {', '.join(SUBJECT_COLUMNS)})")
        subjects: dict[str, SubjectBody] = {}
        for i, raw in enumerate(reader, start=2):
            row = {(k or "").strip(): (v or "").strip() for k, v in raw.items()}
            name = row["subject"]
            if not name:
                raise SubjectsTableError(f"{path}: row {i}: field subject: empty")
            if name in subjects:
                raise SubjectsTableError(f"{path}: row {i}: field subject: {name!r} appears twice")
            height = _number(path, i, "height_m", row["height_m"], HEIGHT_RANGE, "m")
            mass = _number(path, i, "mass_kg", row["mass_kg"], MASS_RANGE, "kg")
            sex = row["sex"].lower()
            if sex not in DE_LEVA:
                raise SubjectsTableError(f"{path}: row {i}: field sex: unknown sex "
                                         f"{row['sex']!r} (choose from {', '.join(DE_LEVA)})")
            subjects[name] = SubjectBody(name, height, mass, sex)
    if not subjects:
        raise SubjectsTableError(f"{path}: no subjects (the table has a header only)")
    return subjects


def _number(path: Path, row: int, name: str, text: str, bounds: tuple[float, float],
            unit: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise SubjectsTableError(f"{path}: row {row}: field {name}: not a number: "
                                 f"{text!r}") from None
    lo, hi = bounds
    if not (math.isfinite(value) and lo <= value <= hi):
        raise SubjectsTableError(f"{path}: row {row}: field {name}: {text} {unit} is outside "
                                 f"[{lo:g}, {hi:g}] {unit}")
    return value


@dataclass(frozen=True)
class BankSpec:
    """What a body's bank is besides the body: its size and seeds, the lab's observation and the
    solver. The defaults are those of docs/results.md's own-body banks (64 rises at omegas from
    U(0, 1), seed 1, each observed ten times at 100 Hz with 2 mm noise), solved by the fast
    parabola search: about 10 min a bank on one core."""

    n: int = 64
    seed: int = 1
    observations: int = 10
    start_noise: float = 0.03
    rate: float = 100.0
    noise: float = 0.002
    rise_window: tuple[float, float] = (RISE_ONSET, RISE_END)
    solver: OptimalConfig = field(default_factory=lambda: OptimalConfig(**WELL_POSED_PHYSICS))
    #: the experiment's motor noise: None for the noise-free body's optima; else each rise is
    #: the noisy body's reference, executed once with this noise
    #: (:func:`squatsim.optimal.noisy_reference.solve_noisy_bank`)
    motor_noise: MotorNoise | None = None

    def __post_init__(self) -> None:
        if self.n < 1 or self.observations < 1:
            raise ValueError(f"bank: need n >= 1 and observations >= 1, got {self.n}, "
                             f"{self.observations}")

    def experiment(self) -> dict:
        """The experiment a bank is for: its push's gain and the body's motor noise."""
        return {"perturbation_gain": self.solver.perturbation_gain,
                "motor_noise": None if self.motor_noise is None else self.motor_noise.record()}


def bank_config(body: SubjectBody | BodyModel, spec: BankSpec = BankSpec()) -> dict:
    """Everything that makes the bank of ``body`` (JSON types): what :func:`bank_key` hashes."""
    config = {
        "version": CACHE_VERSION,
        "code": code_digest(),
        "body": {"height": float(body.height), "mass": float(body.mass), "sex": body.sex},
        "task": dict(WELL_POSED_TASK),
        "optimal": asdict(spec.solver),
        "anchors": list(ANCHOR_OMEGAS),
        "bank": {"n": spec.n, "seed": spec.seed, "start_noise_rad": spec.start_noise,
                 "observations": spec.observations, "rate_hz": spec.rate, "noise_m": spec.noise,
                 "rise_window": list(spec.rise_window)},
        "experiment": spec.experiment(),
    }
    return json.loads(json.dumps(config))


def code_digest(packages: tuple[str, ...] = BANK_CODE) -> str:
    """The first 16 hex digits of the SHA-256 of the packages' Python sources (name and text,
    in name order): the version of the code that makes a bank, in a checkout or an install."""
    import importlib

    h = hashlib.sha256()
    for name in packages:
        folder = Path(importlib.import_module(name).__file__).parent
        for path in sorted(folder.glob("*.py")):
            h.update(f"{name}.{path.stem}\0".encode() + path.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def bank_key(config: dict) -> str:
    """The cache key of a :func:`bank_config`: the first 16 hex digits of its SHA-256."""
    text = json.dumps(config, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def default_cache() -> Path:
    """``SQUATSIM_BODY_BANKS``, else ``squatsim/body-banks`` in the user's cache folder
    (:func:`squatsim.optimal.compile_cache.user_cache`)."""
    value = os.environ.get("SQUATSIM_BODY_BANKS", "")
    return Path(value) if value else user_cache("body-banks")


def cached_bank(body: SubjectBody | BodyModel, spec: BankSpec = BankSpec(),
                cache: str | Path | None = None) -> Path | None:
    """The cached bank file of ``body``, or None if it has not been built."""
    path = _entry(bank_config(body, spec), cache) / "bank.npz"
    return path if path.is_file() else None


def body_bank(body: SubjectBody | BodyModel, spec: BankSpec = BankSpec(),
              cache: str | Path | None = None, *, log: Callable[[str], None] = print,
              solve: Callable[..., object] | None = None, workers: int = 1,
              backend: str = "local", ray_address: str | None = None) -> Path:
    """The bank file of ``body``: read from the cache if its key is there, else solved (resuming
    an interrupted build of the same key) in ``workers`` shards
    (:func:`squatsim.optimal.shards.solve_sharded`), written and recorded. ``solve`` replaces
    :func:`squatsim.optimal.reference.solve_bank` (tests)."""
    from squatsim.optimal.reference import bank_from_solutions, solve_bank
    from squatsim.optimal.shards import solve_sharded

    config = bank_config(body, spec)
    folder = _entry(config, cache)
    path = folder / "bank.npz"
    what = f"{body.height:g} m, {body.mass:g} kg, {body.sex}"
    if path.is_file():
        log(f"body bank ({what}): reusing {path} (key {folder.name})")
        return path
    kind = "optimal" if spec.motor_noise is None else "noisy reference"
    log(f"body bank ({what}; push gain {spec.solver.perturbation_gain:g}, motor noise "
        f"{spec.experiment()['motor_noise']}): building {spec.n} {kind} rises in {folder} "
        f"(key {folder.name}; resumable)")
    folder.mkdir(parents=True, exist_ok=True)
    model = body if isinstance(body, BodyModel) else body.body()
    if spec.motor_noise is None:
        solve, how = solve or solve_bank, {"start_noise": spec.start_noise,
                                           "anchors": ANCHOR_OMEGAS}
    else:
        from squatsim.optimal.noisy_reference import solve_noisy_bank
        from squatsim.optimal.stochastic import StochasticConfig

        solve = solve or solve_noisy_bank
        how = {"stochastic": StochasticConfig(motor_noise=spec.motor_noise, iterations=1)}
    solve_sharded(solve, folder, spec.n, workers=workers, backend=backend,
                  ray_address=ray_address, log=log, seed=spec.seed, body=model,
                  task=dict(WELL_POSED_TASK), config=spec.solver, **how)
    bank = bank_from_solutions(folder, rate=spec.rate, noise=spec.noise, seed=spec.seed,
                               rise_window=spec.rise_window, n=spec.n,
                               observations=spec.observations)
    write_json_atomic(folder / "body-bank.json", {"key": folder.name, "config": config,
                                                  "counts": bank.meta["counts"]})
    bank.save(path)  # atomic, and last: a bank.npz in the cache is a finished entry
    log(f"body bank ({what}): wrote {path} ({bank.meta['counts']})")
    return path


def _entry(config: dict, cache: str | Path | None) -> Path:
    """The cache folder of the bank that ``config`` (:func:`bank_config`) describes."""
    return Path(cache if cache is not None else default_cache()) / bank_key(config)


def group_by_body(files, subjects: dict[str, SubjectBody], *, table: str | Path = "the table",
                  units: str = "m", forward_sign: int = 1
                  ) -> tuple[list[tuple[list[SubjectBody], list[Path]]], list[str]]:
    """The subject CSV ``files`` grouped by body: ``[(subjects, files)]`` in the files' order,
    one group per distinct body of ``subjects`` (the table, :func:`read_subjects`), and one
    message per file that cannot be placed (unreadable, or naming a subject not in ``table``);
    those files are left out, the others are still grouped."""
    from comtraj import TrajectoryError, read_csv

    groups: dict[str, tuple[list[SubjectBody], list[Path]]] = {}
    errors: list[str] = []
    for f in map(Path, files):
        try:
            names = list(dict.fromkeys(t.subject for t in read_csv(f, units=units,
                                                                     forward_sign=forward_sign)))
        except TrajectoryError as exc:
            errors.append(str(exc))
            continue
        unknown = [n for n in names if n not in subjects]
        if unknown:
            errors.append(f"{f}: field subject: {', '.join(map(repr, unknown))} not in the "
                          f"subjects table {table}")
            continue
        bodies = {bank_key(bank_config(subjects[n])) for n in names}
        if len(bodies) > 1:
            errors.append(f"{f}: field subject: subjects {', '.join(names)} have different "
                          f"bodies in {table}; give each body's subjects files of their own")
            continue
        who, where = groups.setdefault(bodies.pop(), ([], []))
        who.extend(subjects[n] for n in names if subjects[n] not in who)
        where.append(f)
    return list(groups.values()), errors
