"""The protocol a material card is run under: the rolling model, force velocity, timestep and
rig geometry. `reposelab calibrate` writes the one it calibrated under to the card's
[calibration] table; the GUI, saving a card whose protocol the user changed, writes the new one
to a [protocol] table and leaves [calibration] as the record of how the values were found.

A calibrated value holds only under its own protocol (EDEM's rolling torque creeps with the
step; the fill and the lift's end move the angle: README, "The fill" and "The pile keeps
creeping after it is read"), so the pile command and the GUI run a card under the protocol it
names ([protocol] first, then [calibration]) unless told otherwise. A card with neither gets
the engine's defaults.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Mapping

from dem.contact import ContactModel
from dem.materials import load_card_table
from dem.rigs.lifting_cylinder import DEFAULT_DT_FRACTION, LiftingCylinderGeometry, geometry_from_table


@dataclass(frozen=True)
class CardProtocol:
    rolling: str = ContactModel.rolling
    force_velocity: str = ContactModel.force_velocity
    dt_fraction: float = DEFAULT_DT_FRACTION
    geometry: LiftingCylinderGeometry = field(default_factory=LiftingCylinderGeometry)
    # the table it came from: "calibration" (the one the card's values were calibrated under),
    # "protocol" (set since, by the GUI's save), "" (the card names none: the engine's defaults)
    origin: str = ""

    @property
    def named(self) -> bool:
        """The card names this protocol (else these are the defaults)."""
        return bool(self.origin)

    @property
    def calibrated(self) -> bool:
        """The card's values were calibrated under this very protocol."""
        return self.origin == "calibration"

    @classmethod
    def of_card(cls, card: Mapping, where: str = "the card") -> "CardProtocol":
        origin = "protocol" if "protocol" in card else "calibration" if "calibration" in card else ""
        if not origin:
            return cls()
        table, d = card[origin], cls()
        try:
            protocol = cls(rolling=str(table.get("rolling", d.rolling)),
                           force_velocity=str(table.get("force_velocity", d.force_velocity)),
                           dt_fraction=float(table.get("dt_fraction", d.dt_fraction)),
                           geometry=geometry_from_table(table.get("geometry", {})), origin=origin)
            protocol.contact_model()  # refuses an unknown rolling model or force velocity
        except (AttributeError, TypeError, ValueError) as err:
            raise ValueError(f"{where}: its [{origin}] table cannot be run: {err}") from None
        if not 0 < protocol.dt_fraction <= 0.5:
            raise ValueError(f"{where}: [{origin}] dt_fraction {protocol.dt_fraction} must lie in (0, 0.5]")
        return protocol

    @classmethod
    def of_path(cls, path: str | Path) -> "CardProtocol":
        return cls.of_card(load_card_table(path), where=str(path))

    def contact_model(self) -> ContactModel:
        return ContactModel(rolling=self.rolling, force_velocity=self.force_velocity)

    def with_changes(self, **changes) -> "CardProtocol":
        """The protocol with some settings overridden; None leaves a setting as the card has it."""
        return replace(self, **{k: v for k, v in changes.items() if v is not None})

    def same_run(self, other: "CardProtocol") -> bool:
        """Both run a pile the same way, wherever each was written (lengths that went through the
        GUI's millimetres and back may differ in the last bit: equal to 1e-12)."""
        mine, theirs = asdict(replace(self, origin="")), asdict(replace(other, origin=""))
        mine |= mine.pop("geometry")
        theirs |= theirs.pop("geometry")
        return mine.keys() == theirs.keys() and all(
            math.isclose(v, theirs[k], rel_tol=1e-12) if isinstance(v, float) else v == theirs[k]
            for k, v in mine.items())

    def to_table(self, source: str) -> dict:
        """The card's [protocol] table that reads back as this protocol (of_card)."""
        return {"source": source, "rolling": self.rolling, "force_velocity": self.force_velocity,
                "dt_fraction": float(self.dt_fraction), "geometry": asdict(self.geometry)}

    def heading(self) -> str:
        """How a card names it, for the GUI: '<calibrated|set> under <describe()>'."""
        if not self.named:
            return f"engine defaults: {self.describe()}"
        verb = "calibrated under" if self.calibrated else "set to run under"
        return f"{verb} {self.describe()}"

    def describe(self) -> str:
        g = self.geometry
        fill = "until at rest" if g.fill_until_settled else f"{g.fill_time_s:g} s"
        lift = "until clear" if g.lift_until_clear else f"{g.lift_height_m * 1e3:g} mm"
        return (f"rolling {self.rolling}, force velocity {self.force_velocity}, dt {self.dt_fraction:g} T_R, "
                f"{g.fill_packing} fill {fill}, lift {lift}")
