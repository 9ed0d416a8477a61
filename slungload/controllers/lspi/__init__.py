"""Online LSPI (Palunko et al., ICRA 2013): Chebyshev and quadratic bases, the generic agent,
the load tracker (controller kind "lspi", registered on import) and its reward."""

from slungload.controllers.lspi.agent import (LSPIAgent, LSPIConfig, decay_from_half_life, discount_from_horizon,
                                              guarded_solve)
from slungload.controllers.lspi.basis import ChebyshevBasis
from slungload.controllers.lspi.quadratic import QuadraticBasis
from slungload.controllers.lspi.reward import tracking_reward
from slungload.controllers.lspi.tracker import LSPITracker, LSPITrackerConfig

__all__ = ["ChebyshevBasis", "LSPIAgent", "LSPIConfig", "LSPITracker", "LSPITrackerConfig", "QuadraticBasis",
           "decay_from_half_life", "discount_from_horizon", "guarded_solve", "tracking_reward"]
