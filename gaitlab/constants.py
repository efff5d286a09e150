"""Physical constants shared by every layer (the model, the patterns, the simulator, the analysis)."""

#: Standard gravity, m/s²: the default wherever a caller gives none (SimParams, SimLog, the
#: walking patterns, the feed-forward, validate). A run's own g travels with it
#: (``SimParams.gravity_m_s2`` → ``SimLog.gravity_m_s2`` → the analysis).
STANDARD_GRAVITY_M_S2 = 9.81

__all__ = ["STANDARD_GRAVITY_M_S2"]
