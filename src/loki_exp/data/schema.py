"""Vocabularies shared by every reader, the window builder and the models.

The raw strings are LOKI's own (``reference/loki_format.md`` §9); the *model classes* are the
supplement's: an 8-way vehicle head and a 5-way pedestrian head, each with a ``None`` class so that
a one-hot of both fits every agent (21 inputs per observed frame = 2 position + 8 + 5 + 6 lane flags).
"""

from __future__ import annotations

# ---------------------------------------------------------------------------------------- agents
VEHICLE_CLASSES: tuple[str, ...] = ("Car", "Truck", "Van", "Bus", "Motorcyclist", "Bicyclist")
PEDESTRIAN_CLASSES: tuple[str, ...] = ("Pedestrian", "Wheelchair")
AGENT_CLASSES: tuple[str, ...] = VEHICLE_CLASSES + PEDESTRIAN_CLASSES
AGENT_CLASS_INDEX: dict[str, int] = {name: i for i, name in enumerate(AGENT_CLASSES)}

#: Non-agent rows of label3d: static markers.
ROAD_ENTRANCE_EXIT = "Road_Entrance_Exit"
POTENTIAL_DESTINATION = "Potential_Destination"
MARKER_CLASSES: tuple[str, ...] = (ROAD_ENTRANCE_EXIT, POTENTIAL_DESTINATION)

#: All 12 keys of a label2d JSON file, in the order the release writes them.
LABEL2D_KEYS: tuple[str, ...] = (
    "Car", "Bus", "Truck", "Van", "Motorcyclist", "Bicyclist", "Pedestrian", "Wheelchair",
    "Traffic_Sign", "Traffic_Light", "Potential_Destination", "Road_Entrance_Exit",
)

AGENT_TYPES: tuple[str, ...] = ("vehicle", "pedestrian")
VEHICLE, PEDESTRIAN = 0, 1  # integer codes of ``agent_type`` in a SceneBatch


def agent_type_of(agent_class: str) -> str:
    """``vehicle`` or ``pedestrian`` for a LOKI agent class; KeyError names an unknown class."""
    if agent_class in VEHICLE_CLASSES:
        return "vehicle"
    if agent_class in PEDESTRIAN_CLASSES:
        return "pedestrian"
    raise KeyError(f"unknown agent class {agent_class!r}; expected one of {AGENT_CLASSES}")


# ------------------------------------------------------------------------------ raw action labels
NONE_LABEL = "None"  # LOKI writes the literal string None for "not applicable"

VEHICLE_STATES: tuple[str, ...] = (
    "Stopped", "Parked", "Other moving",
    "Lane change to the left", "Lane change to the right",
    "Cut in to the left", "Cut in to the right",
    "Turn left", "Turn right",
)
PEDESTRIAN_ACTIONS: tuple[str, ...] = ("Moving", "Crossing the road", "Waiting to cross", "Stopped")

# -------------------------------------------------------------------------------- model classes
#: Vehicle intention/action classes of the 8-way head (supplement §B.1): lane changes merged,
#: cut-ins kept as a class of their own but never trained on (their samples get no loss).
VEHICLE_INTENTS: tuple[str, ...] = (
    "Moving", "Stopped", "Parked", "Lane change", "Turn left", "Turn right", "Cut in", "None",
)
PEDESTRIAN_INTENTS: tuple[str, ...] = ("Moving", "Waiting to cross", "Crossing the road", "Stopped", "None")
NUM_VEHICLE_INTENTS = len(VEHICLE_INTENTS)  # 8
NUM_PEDESTRIAN_INTENTS = len(PEDESTRIAN_INTENTS)  # 5
VEHICLE_NONE = VEHICLE_INTENTS.index("None")
PEDESTRIAN_NONE = PEDESTRIAN_INTENTS.index("None")
#: Classes the paper scores in its confusion matrices (no None, no Cut in).
VEHICLE_SCORED_INTENTS: tuple[int, ...] = tuple(range(6))
PEDESTRIAN_SCORED_INTENTS: tuple[int, ...] = tuple(range(4))

VEHICLE_STATE_TO_INTENT: dict[str, int] = {
    "Other moving": 0,
    "Stopped": 1,
    "Parked": 2,
    "Lane change to the left": 3,
    "Lane change to the right": 3,
    "Turn left": 4,
    "Turn right": 5,
    "Cut in to the left": 6,
    "Cut in to the right": 6,
    NONE_LABEL: VEHICLE_NONE,
}
PEDESTRIAN_ACTION_TO_INTENT: dict[str, int] = {
    "Moving": 0,
    "Waiting to cross": 1,
    "Crossing the road": 2,
    "Stopped": 3,
    NONE_LABEL: PEDESTRIAN_NONE,
}

#: Intention-ignore value in ``SceneBatch.fut_intent`` (unknown future label, padding).
IGNORE_INTENT = -1

# ---------------------------------------------------------------------------------- lane flags
#: The six flags of label3d column 13, in file order, as tracks-table column names.
LANE_FLAG_NAMES: tuple[str, ...] = (
    "Right turn", "Left turn", "Go forward", "U turn", "Lane change not possible", "None of the above",
)
LANE_COLUMNS: tuple[str, ...] = (
    "lane_right_turn", "lane_left_turn", "lane_go_forward", "lane_u_turn",
    "lane_change_not_possible", "lane_none_of_the_above",
)

# ------------------------------------------------------------------------------- signal flags
#: What LOKI's camera-view environment labels say about the signals at a frame, per agent row
#: (beyond the paper's inputs; the model reads them only with ``model.traffic_light_input``):
#: the colours of the traffic lights in view (1/0 each; several lights OR together; all 0 when
#: none is in view) and whether the agent is on the ego's road (its 2D ``relative_position`` is a
#: lane number: 1; ``None of the above``: 0; no 2D record: -1, unknown, as for the lane flags).
SIGNAL_COLUMNS: tuple[str, ...] = ("light_red", "light_yellow", "light_green", "light_green_arrow", "on_ego_road")
#: The signal columns where nothing is known: no light in view, the road unknown (ETH/UCY, absent rows).
SIGNAL_UNKNOWN: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, -1.0)
#: The colour words of ``traffic_light_state`` entries ("Red round", "Green left", ...).
TRAFFIC_LIGHT_COLOURS: tuple[str, ...] = ("Red", "Yellow", "Green")
TRAFFIC_LIGHT_NOT_VISIBLE = "Not visible"
RELATIVE_POSITION_OFF_ROAD = "None of the above"

# ------------------------------------------------------------------------------ tracks table
#: Canonical columns of the tracks table (DESIGN.md): every reader returns exactly these.
TRACK_COLUMNS: tuple[str, ...] = (
    "scenario", "frame", "t", "track_id", "agent_class", "agent_type",
    "x", "y", "heading", "length", "width", "action",
) + LANE_COLUMNS + SIGNAL_COLUMNS

# --------------------------------------------------------------------------- evaluation groups
#: Evaluation categories per target (paper Tables 2 and 3), the columns of ``SceneBatch.category``.
CATEGORIES: tuple[str, ...] = ("pedestrian", "vehicle", "lane_change", "turn")

# ---------------------------------------------------------------------------------- ETH/UCY
#: The five ETH/UCY scenes, each the test split of one leave-one-out fold (``data.split``); read by
#: the ETH/UCY reader (``loki_exp.data.ethucy``) and the results table (``loki_exp.results``).
ETHUCY_SPLITS: tuple[str, ...] = ("eth", "hotel", "univ", "zara1", "zara2")

#: The data splits every source yields and the data module batches.
SPLITS: tuple[str, ...] = ("train", "val", "test")
