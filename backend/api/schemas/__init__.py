"""Request and response models, named by their role (Create / Update / Public).

Every request model refuses unknown fields and non-finite numbers; lists come
wrapped as {data, count}. One module per resource; every model is re-exported here,
so `from smalab.backend.api import schemas as s` reaches them all.
"""

from smalab.backend.api.schemas.base import (
    MAX_ID,
    Message,
)
from smalab.backend.api.schemas.calibration import (
    CalibrationActivate,
    CalibrationJobPublic,
    CalibrationPublic,
    CalibrationsPublic,
    ConstitutiveCalibrationCreate,
    ThermalCalibrationCreate,
)
from smalab.backend.api.schemas.gains import (
    AppliedGainsPublic,
    GainsPatch,
    GainsPublic,
    GainsUpdate,
    ModelGainsPublic,
    ModelGainsUpdate,
    PaperGainsPublic,
    PaperGainsUpdate,
)
from smalab.backend.api.schemas.health import (
    HealthPublic,
    Lateness,
    LeaseCreate,
    LeaseGranted,
    LeasePublic,
    LoopHealth,
    SafetyAction,
    SafetyPublic,
    SessionPublic,
    SimClockHealth,
    StallRequest,
)
from smalab.backend.api.schemas.runs import (
    NoteCreate,
    NotePublic,
    QueuePublic,
    RunCreate,
    RunEventsPublic,
    RunLinks,
    RunMetadata,
    RunPublic,
    RunsPublic,
    WireProgramCreate,
    WirePublic,
)
from smalab.backend.api.schemas.trajectories import (
    Preview,
    RigPublic,
    TrajectoriesPublic,
    TrajectoryPreview,
    TrajectoryPublic,
    TrajectorySummary,
)
from smalab.backend.api.schemas.view import (
    ReplayRequest,
    ViewPublic,
    WireDrawn,
)

__all__ = [
    "AppliedGainsPublic",
    "CalibrationActivate",
    "CalibrationJobPublic",
    "CalibrationPublic",
    "CalibrationsPublic",
    "ConstitutiveCalibrationCreate",
    "GainsPatch",
    "GainsPublic",
    "GainsUpdate",
    "HealthPublic",
    "Lateness",
    "LeaseCreate",
    "LeaseGranted",
    "LeasePublic",
    "LoopHealth",
    "MAX_ID",
    "Message",
    "ModelGainsPublic",
    "ModelGainsUpdate",
    "PaperGainsPublic",
    "PaperGainsUpdate",
    "Preview",
    "NoteCreate",
    "NotePublic",
    "QueuePublic",
    "ReplayRequest",
    "RigPublic",
    "RunCreate",
    "RunEventsPublic",
    "RunLinks",
    "RunMetadata",
    "RunPublic",
    "RunsPublic",
    "SafetyAction",
    "SafetyPublic",
    "SessionPublic",
    "SimClockHealth",
    "StallRequest",
    "ThermalCalibrationCreate",
    "TrajectoriesPublic",
    "TrajectoryPreview",
    "TrajectoryPublic",
    "TrajectorySummary",
    "ViewPublic",
    "WireDrawn",
    "WireProgramCreate",
    "WirePublic",
]
