"""Test fixture (not the project's code): the limited arm of scenarios/plants/arm_limited.toml written by
hand with pythonfmu, as a user would, sharing nothing with pptc.plant:

    applied_k = clip(clip(v_k, a_{k-1} - R dt, a_{k-1} + R dt), v_min, v_max)   (range only at the first point)
    aleph: the exact backlash-like hysteresis jump (eq. 2) from the previous applied value
    x1' = x2,  x2' = -(grav/l) sin x1 - b/(m l^2) x2 + aleph/(m l^2)            (classical RK4, aleph held)
"""

import math

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real


class PptcHandArm(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.v = 0.0
        self.x1 = self.x2 = self.aleph = self.v_applied = 0.0
        self.m, self.l, self.b, self.grav = 1.0, 0.5, 0.1, 9.81
        self.hbar, self.iota, self.Lambda = 1.0, 3.1635, 0.345
        self.v_min, self.v_max, self.v_rate_max = -1.5, 1.5, 50.0
        self.max_substep = 1e-3
        self.previous = None           # (applied, t) of the previous communication point
        self.memory_v = 0.0            # the hysteresis' last input
        self.register_variable(Real("v", causality=Fmi2Causality.input, start=0.0))
        for name in ("x1", "x2", "aleph", "v_applied"):
            self.register_variable(Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                        initial=Fmi2Initial.exact))
        for name in ("m", "l", "b", "grav", "hbar", "iota", "Lambda", "v_min", "v_max", "v_rate_max", "max_substep"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))

    def _hysteresis(self, v1):
        v0 = self.memory_v
        if v1 == v0:
            return self.aleph
        s = 1.0 if v1 > v0 else -1.0
        c = s * (self.Lambda - self.iota) / self.hbar
        w0 = self.aleph - self.iota * v0
        return self.iota * v1 + c + (w0 - c) * math.exp(-self.hbar * abs(v1 - v0))

    def _rhs(self, x1, x2):
        ml2 = self.m * self.l ** 2
        return x2, -(self.grav / self.l) * math.sin(x1) - self.b / ml2 * x2 + self.aleph / ml2

    def do_step(self, current_time, step_size):
        u = self.v
        if self.previous is not None:
            a, t = self.previous
            room = self.v_rate_max * (current_time - t)
            u = min(max(u, a - room), a + room)
        u = min(max(u, self.v_min), self.v_max)
        self.previous = (u, current_time)
        self.aleph = self._hysteresis(u)
        self.memory_v = self.v_applied = u
        n = max(1, math.ceil(step_size / self.max_substep * (1.0 - 1e-9)))
        hs = step_size / n
        x1, x2 = self.x1, self.x2
        for _ in range(n):
            k1 = self._rhs(x1, x2)
            k2 = self._rhs(x1 + 0.5 * hs * k1[0], x2 + 0.5 * hs * k1[1])
            k3 = self._rhs(x1 + 0.5 * hs * k2[0], x2 + 0.5 * hs * k2[1])
            k4 = self._rhs(x1 + hs * k3[0], x2 + hs * k3[1])
            x1 += hs / 6.0 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
            x2 += hs / 6.0 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
        self.x1, self.x2 = x1, x2
        return True
