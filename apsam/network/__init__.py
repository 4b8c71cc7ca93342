"""APSAM on n ports: device scans on a described network.

:mod:`.description` reads the network (buses, branches, shunts, the infinite bus, the ports)
and gives its MSD ``Z_net``; :mod:`.determinant` the n-port ``D = det(I + Z_net Y_dev)``;
:mod:`.realisation` the network as an exact descriptor system and the zeros of D from the
closed loop; :mod:`.fit` the devices' global models; :mod:`.verdict` the rules;
:mod:`.share` each device's share of the critical mode; :mod:`.assess` the whole
(:func:`assess_network`); :mod:`.files` the multi-port response files and a measured
``Z_net``. Method: ``docs/method/network.md``.
"""

from .assess import NetworkAssessment, assess_network
from .description import AssessmentNetwork, load_network, network_from_mapping
from .files import (
    MeasuredNetwork,
    MultiPortResponse,
    in_network_frame,
    measured_network,
    read_multiport,
    write_multiport,
)

__all__ = ["AssessmentNetwork", "MeasuredNetwork", "MultiPortResponse", "NetworkAssessment",
           "assess_network", "in_network_frame", "load_network", "measured_network",
           "network_from_mapping", "read_multiport", "write_multiport"]
