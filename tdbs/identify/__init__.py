"""System identification of an electrically driven arm from its logs (docs/identification.md):
the excitation (``tdbs excite``), the regressor, the logs, the physically consistent fit and
the identified robot folder (``tdbs identify``)."""

from .excitation import Excitation, design
from .identification import SCALES, Identification, identify

__all__ = ["identify", "Identification", "SCALES", "design", "Excitation"]
