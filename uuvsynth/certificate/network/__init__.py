"""certificate.network — the network certificate: is the linear loop stable on the network ``verify`` flies?

The door of this room: the other stages import from here, never from its modules. The certificate
itself is :mod:`uuvsynth.certificate.network.certificate`; the modules beside it are its pieces.
"""

from .certificate import NOTE_NOISE, NOTE_SATURATION, NetworkCertificate, describe, network_certificate
from .loss import mean_square_radius
from .margins import MARGIN_STEP, Margin, network_margins
from .noise import predicted_noise
from .period import HYPERPERIOD_LIMIT, certified_period, law_radius

__all__ = ["HYPERPERIOD_LIMIT", "MARGIN_STEP", "NOTE_NOISE", "NOTE_SATURATION", "Margin", "NetworkCertificate",
           "certified_period", "describe", "law_radius", "mean_square_radius", "network_certificate",
           "network_margins", "predicted_noise"]
