"""A small valid scenario (Example 2 over 0.05 s) that the malformed-scenario tests mutate."""

BASE = """\
name = "mini"

[experiment]
start = 0.0
stop = 0.05
step = 1e-3
order = "gauss-seidel"

[instances.plant]
fmu = "PptcPlantExample2"
parameters = { iota = 3.1635 }

[instances.controller]
fmu = "PptcControllerN2"
parameters = { m = 3 }

[[connections]]
from = "plant.x1"
to = "controller.x1"

[[connections]]
from = "plant.x2"
to = "controller.x2"

[[connections]]
from = "controller.v"
to = "plant.v"

[output]
record = ["plant.x1", "controller.v"]
decimation = 1

[[analysis]]
e1 = "controller.e1"
v = "controller.v"
"""
