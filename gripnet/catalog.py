"""The paper's experimental setup as data: objects (Table 1), grip settings (Table 2), users.

Everything that the synthetic generator, the safety tables and the reports need to know about
the paper's experiment lives here, once.
"""

from __future__ import annotations

from dataclasses import dataclass

GESTURES = ("pinch", "grasp")
ORIENTATIONS = ("horizontal", "vertical")
HAND_RELATIONS = ("overhand", "underhand", "none")


@dataclass(frozen=True)
class HandoverObject:
    """One construction object of Table 1.

    ``grip_positions`` are fractions of the length from the end the receiver reaches first;
    ``com_position`` is the centre of mass on the same axis. The paper gives the number of grip
    locations (5 per board, 4 per hammer handle, 1 per glue tube) but not where they are; the
    positions below spread them along the graspable part.
    """

    name: str
    mass_kg: float
    length_m: float
    grip_diameter_m: float
    grip_positions: tuple[float, ...]
    com_position: float

    @property
    def n_locations(self) -> int:
        return len(self.grip_positions)


# Table 1 of the paper. The bolt's number of grip locations is not stated; it is gripped
# like the short tubes, at one place.
OBJECTS: dict[str, HandoverObject] = {
    o.name: o
    for o in (
        HandoverObject("bolt", 0.216, 0.261, 0.010, (0.5,), 0.5),
        HandoverObject("roof_board", 0.301, 0.755, 0.024, (0.1, 0.3, 0.5, 0.7, 0.9), 0.5),
        HandoverObject("wood_board", 0.846, 0.596, 0.098, (0.1, 0.3, 0.5, 0.7, 0.9), 0.5),
        # Hammers: the head carries most of the mass, so the centre of mass sits near it.
        HandoverObject("hammer_10oz", 0.423, 0.294, 0.028, (0.1, 0.25, 0.4, 0.55), 0.8),
        HandoverObject("hammer_16oz", 0.678, 0.332, 0.035, (0.1, 0.25, 0.4, 0.55), 0.8),
        HandoverObject("great_stuff_glue", 0.472, 0.198, 0.066, (0.5,), 0.5),
        HandoverObject("gorilla_glue", 0.293, 0.172, 0.052, (0.5,), 0.5),
        HandoverObject("flashmate_glue", 0.272, 0.314, 0.042, (0.5,), 0.5),
    )
}


@dataclass(frozen=True)
class GripSetting:
    """One row of Table 2: object orientation, hand relation, gesture."""

    orientation: str
    hand_relation: str
    gesture: str

    @property
    def name(self) -> str:
        if self.hand_relation == "none":
            return f"{self.orientation}_{self.gesture}"
        return f"{self.orientation}_{self.hand_relation}_{self.gesture}"


# Table 2 of the paper: six gesture settings.
GRIP_SETTINGS: tuple[GripSetting, ...] = (
    GripSetting("horizontal", "overhand", "pinch"),
    GripSetting("horizontal", "overhand", "grasp"),
    GripSetting("horizontal", "underhand", "pinch"),
    GripSetting("horizontal", "underhand", "grasp"),
    GripSetting("vertical", "none", "pinch"),
    GripSetting("vertical", "none", "grasp"),
)


def grip_setting(orientation: str, hand_relation: str, gesture: str) -> GripSetting:
    """Look up a Table 2 setting, with an error that lists the valid ones."""
    s = GripSetting(orientation, hand_relation, gesture)
    if s not in GRIP_SETTINGS:
        valid = ", ".join(g.name for g in GRIP_SETTINGS)
        raise ValueError(f"unknown grip setting {s.name!r}; expected one of: {valid}")
    return s


# Section 5.1: receivers' preferred waiting time after first contact, per user and overall.
PAPER_USER_WAIT_MEAN_S: tuple[float, ...] = (1.343, 0.862, 5.460)
PAPER_OVERALL_WAIT_MEAN_S = 2.555

# Sections 5.2.1-5.2.2, Tables 4 and 6: the normalised SVM's grip-state accuracy (%) on the
# paper's real gloves, for known settings (random frames), unseen grip locations and unseen
# gestures. The synthetic world's variation is calibrated against these figures
# (gripnet.synth.generate.calibration_info); they measure the paper's data, not ours.
PAPER_SVM_ACCURACY_PCT: dict[str, float] = {"known": 98.52, "location": 88.79, "gesture": 74.22}
