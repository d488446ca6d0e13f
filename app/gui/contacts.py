"""Contacts tab state: every pair parameter with its measured range, rolling model, presets,
and the material card file. Plain Python, no viser: the GUI only reads and sets these.

Values are validated by dem.materials before they replace the current set, so a rejected value
leaves the previous (valid) set in place.
"""
from __future__ import annotations

import tempfile
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import numpy as np

from app.gui import cardfile
from dem.contact import ContactModel, build_pair_table
from dem.materials import DEFAULT_MATERIAL_CARD, PAIR_PARAMETERS, MaterialSet, load_card_table, load_material_card, pair_key
from dem.rigs.card_protocol import CardProtocol

PRESETS = ("paper calibrated set", "measured midpoints")
MAX_CARD_BYTES = 256 * 1024
PARAMETER_LABELS = {"static_friction": "static friction", "rolling_friction": "rolling friction",
                    "restitution": "restitution"}
# Slider span per parameter (the engine's physical bounds are checked by dem.materials).
SLIDER_SPAN = {"static_friction": (0.0, 1.2, 0.01), "rolling_friction": (0.0, 0.2, 0.002),
               "restitution": (0.05, 1.0, 0.01)}


@dataclass(frozen=True)
class PairRow:
    a: str
    b: str
    parameter: str
    value: float
    measured: tuple[float, float] | None
    source: str

    @property
    def key(self) -> str:
        return f"{self.a}-{self.b}.{self.parameter}"

    @property
    def in_measured_range(self) -> bool | None:
        if self.measured is None:
            return None
        return self.measured[0] - 1e-12 <= self.value <= self.measured[1] + 1e-12


class ContactsModel:
    """The material set the lab uses now, the card it came from, the rolling model and the
    force velocity. A card that names a protocol (`protocol`: the one `reposelab calibrate`
    calibrated it under, or the one a GUI save wrote) brings it: its rolling model and force
    velocity replace the current ones, and the Pile tab takes its timestep and geometry; a card
    without one leaves them."""

    def __init__(self, card_path: str | Path = DEFAULT_MATERIAL_CARD, contact_set: str = "calibrated",
                 rolling: str | None = None, force_velocity: str | None = None):
        self.listeners: list[Callable[["ContactsModel"], None]] = []
        self._model = ContactModel()
        self._load(Path(card_path), contact_set)
        # an explicit choice wins over the card's (ContactModel refuses unknown ones)
        self._model = ContactModel(rolling=rolling or self._model.rolling,
                                   force_velocity=force_velocity or self._model.force_velocity)

    @property
    def rolling(self) -> str:
        return self._model.rolling

    @property
    def force_velocity(self) -> str:
        return self._model.force_velocity

    # ---- loading -------------------------------------------------------------------------
    def _load(self, path: Path, contact_set: str, name: str | None = None) -> None:
        """Read everything first, then replace: a card that fails anywhere replaces nothing."""
        materials = load_material_card(path, contact_set)
        card = load_card_table(path)
        calibrated = load_material_card(path, "calibrated") if "calibrated" in card else materials
        protocol = CardProtocol.of_card(card, where=name or str(path))
        self.card_path, self.contact_set = Path(name or path), contact_set
        self.card, self.materials, self._calibrated, self.protocol = card, materials, calibrated, protocol
        if protocol.named:
            self._model = protocol.contact_model()

    def load_card(self, path: str | Path, contact_set: str = "calibrated") -> None:
        """Replace the set with a card file; on any error the current set stays."""
        self._load(Path(path), contact_set)
        self._changed()

    def load_card_bytes(self, name: str, content: bytes, contact_set: str = "calibrated") -> None:
        """An uploaded card: size-limited, parsed and validated before it replaces anything."""
        if len(content) > MAX_CARD_BYTES:
            raise ValueError(f"{name} is {len(content) // 1024} KiB; a material card is at most "
                             f"{MAX_CARD_BYTES // 1024} KiB of TOML")
        try:
            tomllib.loads(content.decode("utf-8"))
        except (UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
            raise ValueError(f"{name} is not a TOML material card: {err}") from None
        with tempfile.TemporaryDirectory() as d:
            p = Path(d) / "card.toml"
            p.write_bytes(content)
            self._load(p, contact_set, name=name)
        self._changed()

    # ---- reading -------------------------------------------------------------------------
    @property
    def material_names(self) -> list[str]:
        return [m.name for m in self.materials.materials]

    @property
    def wall_names(self) -> list[str]:
        return list(self.card.get("meta", {}).get("walls", ["steel"]))

    def pairs(self) -> list[tuple[str, str]]:
        """Every particle–particle pair, then every particle–wall pair, in card order."""
        names = self.material_names
        walls = [w for w in self.wall_names if w in names]
        particles = [n for n in names if n not in walls]
        out = []
        for i, a in enumerate(particles):
            for b in particles[i:]:
                out.append((a, b))
        for a in particles:
            for w in walls:
                out.append((a, w))
        return [p for p in out if pair_key(*p) in self.materials.pairs or self.measured_range(*p, "static_friction")]

    def measured_range(self, a: str, b: str, parameter: str) -> tuple[float, float] | None:
        table = self.card.get("measured_range", {}).get(parameter, {})
        for key in (f"{a}-{b}", f"{b}-{a}"):
            if key in table:
                lo, hi = table[key]
                return float(lo), float(hi)
        return None

    def range_source(self, parameter: str) -> str:
        return str(self.card.get("measured_range", {}).get(parameter, {}).get("source", ""))

    def value(self, a: str, b: str, parameter: str) -> float:
        return float(getattr(self.materials.pair(a, b), parameter))

    def rows(self) -> list[PairRow]:
        out = []
        for a, b in self.pairs():
            for p in PAIR_PARAMETERS:
                try:
                    v = self.value(a, b, p)
                except ValueError:
                    v = float("nan")
                out.append(PairRow(a, b, p, v, self.measured_range(a, b, p), self.range_source(p)))
        return out

    def contact_model(self) -> ContactModel:
        return self._model

    def pair_table(self) -> np.ndarray:
        return build_pair_table(self.materials, self.contact_model())

    def target_angle_deg(self, component: str = "seed") -> float | None:
        measured = self.card.get("angle_of_repose_deg", {}).get("measured", {})
        return float(measured[component]) if component in measured else None

    def seed_radius_m(self) -> float:
        try:
            return float(self.card["shape"]["seed"]["model_radius_m"]["value"])
        except KeyError:
            raise ValueError(f"card {self.card_path} has no [shape.seed] model_radius_m") from None

    # ---- changing ------------------------------------------------------------------------
    def set_value(self, a: str, b: str, parameter: str, value: float) -> None:
        new = self.materials.with_pair_value(a, b, parameter, float(value))
        new.validate()
        self.materials = new
        self._changed()

    def set_rolling(self, rolling: str) -> None:
        self._model = replace(self._model, rolling=rolling)  # ContactModel refuses an unknown model
        self._changed()

    def set_force_velocity(self, force_velocity: str) -> None:
        self._model = replace(self._model, force_velocity=force_velocity)
        self._changed()

    def apply_preset(self, preset: str) -> None:
        if preset == PRESETS[0]:
            new = MaterialSet(list(self.materials.materials), dict(self._calibrated.pairs), self.materials.source)
        elif preset == PRESETS[1]:
            new = self.materials
            for a, b in self.pairs():
                for p in PAIR_PARAMETERS:
                    r = self.measured_range(a, b, p)
                    if r is not None:
                        new = new.with_pair_value(a, b, p, round(0.5 * (r[0] + r[1]), 6))
        else:
            raise ValueError(f"unknown preset {preset!r}; choose one of {list(PRESETS)}")
        new.validate()
        self.materials = new
        self._changed()

    def _changed(self) -> None:
        for listener in list(self.listeners):
            listener(self)

    # ---- saving --------------------------------------------------------------------------
    def run_protocol(self, dt_fraction: float | None = None, geometry=None) -> CardProtocol:
        """The protocol the lab runs the card under now: the card's, with this tab's rolling
        model and force velocity and the Pile tab's timestep and geometry where given."""
        return self.protocol.with_changes(rolling=self.rolling, force_velocity=self.force_velocity,
                                          dt_fraction=dt_fraction, geometry=geometry)

    def card_text(self, protocol: CardProtocol | None = None) -> str:
        """The card with the lab's pair values. `protocol` (default: run_protocol()) is how it
        is run now; where that differs from the protocol of the card's [calibration] table, it
        is written to a [protocol] table, which a reload and `reposelab pile` then run under,
        while [calibration] stays the record of how the values were calibrated."""
        run = protocol or self.run_protocol()
        pairs = {pair_key(a, b): {p: getattr(v, p) for p in PAIR_PARAMETERS}
                 for (a, b), v in self.materials.pairs.items()}
        card = cardfile.card_with_pairs(self.card, pairs, "calibrated",
                                        note=f"set in the reposelab GUI (rolling model {self.rolling!r}, force velocity {self.force_velocity!r})")
        card.pop("protocol", None)
        recorded = CardProtocol.of_card(card, where=str(self.card_path))
        if not run.same_run(recorded):
            was = f"calibrated under {recorded.describe()}" if recorded.calibrated else "the card named no protocol"
            card["protocol"] = run.to_table(f"set in the reposelab GUI, saved on {cardfile.utc_stamp()}; {was}")
        return cardfile.dumps(card, header=cardfile.saved_header(str(self.card_path)))

    def save_card(self, path: str | Path, protocol: CardProtocol | None = None) -> Path:
        path = Path(path)
        if path.suffix.lower() != ".toml":
            raise ValueError(f"save the material card as a .toml file, not {path.name}")
        text = self.card_text(protocol)
        load_material_card_from_text(text)  # never write a card that would not load
        path.write_text(text, encoding="utf-8")
        return path


def load_material_card_from_text(text: str, contact_set: str = "calibrated") -> MaterialSet:
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "card.toml"
        p.write_text(text, encoding="utf-8")
        return load_material_card(p, contact_set)
