"""Cached oracle runs shared by the closed-loop tests (one process computes each once)."""

from functools import lru_cache

from pptc.oracle import make_case, simulate_continuous, simulate_sampled

# Spec section 7 table: (max |e1|/(omega/2), RMS e1 40-50 s, max |v|, max |aleph|),
# each with one unit of its last printed digit as tolerance.
SPEC_TABLE = {
    "example1": ((0.34, 0.01), (5.6e-3, 0.1e-3), (98.0, 1.0), (306.0, 1.0)),
    "example2": ((0.76, 0.01), (1.1e-2, 0.1e-2), (12.0, 1.0), (35.0, 1.0)),
}
STAT_KEYS = ("max_bound_ratio", "rms_e1", "max_abs_v", "max_abs_aleph")


@lru_cache(maxsize=None)
def continuous(name: str, t_stop: float = 50.0, **kw):
    return simulate_continuous(make_case(name, **dict(kw)), t_stop)


@lru_cache(maxsize=None)
def sampled(name: str, h: float, t_stop: float = 50.0):
    return simulate_sampled(make_case(name), h, t_stop)
