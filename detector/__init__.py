"""Scale-height detection from recorded sleeper-pad loads (see docs/ and the open issues).

Turns a recorded pass into a per-wheel assessment; it knows nothing of HTTP or SQL.
"""
