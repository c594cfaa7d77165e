"""The regression gate (:mod:`analysis.gate.regress`) and the quick suite it ships with (``quick.toml``, ``baseline.csv``)."""
