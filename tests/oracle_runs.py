"""The spec's table of the paper examples' closed-loop figures, for the oracle tests (the runs
themselves are session fixtures: ``continuous_run``, ``sampled_run`` in tests/conftest.py)."""

# Spec section 7 table: (max |e1|/(omega/2), RMS e1 40-50 s, max |v|, max |aleph|),
# each with one unit of its last printed digit as tolerance.
SPEC_TABLE = {
    "example1": ((0.34, 0.01), (5.6e-3, 0.1e-3), (98.0, 1.0), (306.0, 1.0)),
    "example2": ((0.76, 0.01), (1.1e-2, 0.1e-2), (12.0, 1.0), (35.0, 1.0)),
}
STAT_KEYS = ("max_bound_ratio", "rms_e1", "max_abs_v", "max_abs_aleph")
