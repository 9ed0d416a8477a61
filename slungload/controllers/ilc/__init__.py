"""Iterative learning control (Bristow, Tharayil and Alleyne, IEEE CSM 2006): the lifted
norm-optimal update with a Q-filter and the controller kind "ilc" (registered on import)."""

from slungload.controllers.ilc.controller import ILCController, ILCOptions, closed_loop_markov, ilc_options_from_table
from slungload.controllers.ilc.lifted import LiftedAxis, gain_limit, lifted_matrix, q_filter, q_filter_gains

__all__ = ["ILCController", "ILCOptions", "LiftedAxis", "closed_loop_markov", "gain_limit", "ilc_options_from_table",
           "lifted_matrix", "q_filter", "q_filter_gains"]
