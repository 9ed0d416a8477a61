"""Online LSPI (Palunko et al., ICRA 2013): Chebyshev and quadratic bases, the generic agent
and its files, the load tracker (controller kind "lspi", registered on import) and its reward."""

from slungload.controllers.lspi.agent import (
    LSPIAgent,
    LSPIAgentOptions,
    decay_from_half_life,
    discount_from_horizon,
    guarded_solve,
)
from slungload.controllers.lspi.basis import ChebyshevBasis
from slungload.controllers.lspi.persistence import basis_from_dict, read_agent_file, write_agent_file
from slungload.controllers.lspi.quadratic import QuadraticBasis
from slungload.controllers.lspi.reward import tracking_reward
from slungload.controllers.lspi.tracker import LSPITracker, LSPITrackerOptions, tracker_options_from_table

__all__ = ["ChebyshevBasis", "LSPIAgent", "LSPIAgentOptions", "LSPITracker", "LSPITrackerOptions", "QuadraticBasis",
           "basis_from_dict", "decay_from_half_life", "discount_from_horizon", "guarded_solve", "read_agent_file",
           "tracker_options_from_table", "tracking_reward", "write_agent_file"]
