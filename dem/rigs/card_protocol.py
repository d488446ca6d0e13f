"""The protocol a material card was calibrated under: the rolling model, force velocity,
timestep and rig geometry that `reposelab calibrate` writes to the card's [calibration] table.

A calibrated value holds only under its own protocol (EDEM's rolling torque creeps with the
step; the fill and the lift's end move the angle: README, "The fill" and "The pile keeps
creeping after it is read"), so the pile command and the GUI run a card under the protocol it
names unless told otherwise. A card with no [calibration] table gets the engine's defaults.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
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
    calibrated: bool = False  # False: the card has no [calibration] table, these are the defaults

    @classmethod
    def of_card(cls, card: Mapping, where: str = "the card") -> "CardProtocol":
        table = card.get("calibration")
        if table is None:
            return cls()
        d = cls()
        try:
            protocol = cls(rolling=str(table.get("rolling", d.rolling)),
                           force_velocity=str(table.get("force_velocity", d.force_velocity)),
                           dt_fraction=float(table.get("dt_fraction", d.dt_fraction)),
                           geometry=geometry_from_table(table.get("geometry", {})), calibrated=True)
            protocol.contact_model()  # refuses an unknown rolling model or force velocity
        except (TypeError, ValueError) as err:
            raise ValueError(f"{where}: its [calibration] table cannot be run: {err}") from None
        if not 0 < protocol.dt_fraction <= 0.5:
            raise ValueError(f"{where}: [calibration] dt_fraction {protocol.dt_fraction} must lie in (0, 0.5]")
        return protocol

    @classmethod
    def of_path(cls, path: str | Path) -> "CardProtocol":
        return cls.of_card(load_card_table(path), where=str(path))

    def contact_model(self) -> ContactModel:
        return ContactModel(rolling=self.rolling, force_velocity=self.force_velocity)

    def with_changes(self, **changes) -> "CardProtocol":
        """The protocol with some settings overridden; None leaves a setting as the card has it."""
        return replace(self, **{k: v for k, v in changes.items() if v is not None})

    def describe(self) -> str:
        g = self.geometry
        fill = "until at rest" if g.fill_until_settled else f"{g.fill_time_s:g} s"
        lift = "until clear" if g.lift_until_clear else f"{g.lift_height_m * 1e3:g} mm"
        return (f"rolling {self.rolling}, force velocity {self.force_velocity}, dt {self.dt_fraction:g} T_R, "
                f"{g.fill_packing} fill {fill}, lift {lift}")
