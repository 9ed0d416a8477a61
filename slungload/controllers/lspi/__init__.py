"""Online LSPI (Faust et al., ICRA 2013): Chebyshev basis, the generic agent, the load tracker."""

from slungload.controllers.lspi.agent import LSPIAgent, LSPIConfig, guarded_solve
from slungload.controllers.lspi.basis import ChebyshevBasis

__all__ = ["ChebyshevBasis", "LSPIAgent", "LSPIConfig", "guarded_solve"]
