"""Pure NumPy/SciPy analysis of SimLog arrays: CoM, ZMP, CoP, foot switches, gait metrics.

Modules: ``com`` (CoM, momenta, derivatives), ``zmp`` (contact and multibody ZMP),
``support`` (support polygon and margins), ``footswitch`` (switches, basograph, phase),
``gait`` (events, strides, spatiotemporal parameters), ``metrics`` (the two entry points
below), ``signals`` (the GaitSignals contract), ``params`` (AnalysisParams: every threshold and
setting, defined once), ``runs`` (run-length encoding).
"""

from gaitlab.analysis.metrics import common_metrics, compute_signals
from gaitlab.analysis.params import AnalysisParams
from gaitlab.analysis.signals import GaitSignals

__all__ = ["AnalysisParams", "GaitSignals", "common_metrics", "compute_signals"]
