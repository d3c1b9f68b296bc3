"""``pptc design PLANT.toml --out SCENARIO.toml``: a starting design for a plant description."""

from __future__ import annotations

from ..errors import EXIT_OK, EXIT_USAGE, InputError
from .common import RAW, parse_set

__all__ = ["register", "command"]


def register(sub) -> None:
    d = sub.add_parser(
        "design", help="write a starting design (a runnable scenario) for a plant description",
        description="Write a runnable scenario for a plant description: the controller of its order with the "
                    "plant's known input gains and actuator limits (the law that knows them), and gains k, r "
                    "searched on the batch engine over a grid of the documented rule (docs/design.md), on the "
                    "nominal plant and on draws of +-30 %% hysteresis, at sampling steps from 1 ms down until one "
                    "holds (at most about 2 minutes). The funnel and the reference are given with --set, as in "
                    f"pptc run. Exit codes: {EXIT_OK} written, {EXIT_USAGE} bad input, 3 no design held on every "
                    "point of the search (the best is written all the same).",
        epilog="examples:\n  pptc design scenarios/plants/motor_link.toml --out motor-design.toml "
               "--set controller.yr_amplitude=0.5 --set controller.w2=0.04 --set controller.w1=0.5 "
               "--set controller.w3=1\n  pptc design my_plant.toml --out my-design.toml --stop 30",
        formatter_class=RAW)
    d.add_argument("plant", metavar="PLANT.toml", help="plant description file")
    d.add_argument("--out", metavar="SCENARIO.toml", required=True, help="the scenario file to write")
    d.add_argument("--set", metavar="controller.NAME=VALUE", action="append", default=[],
                   help="a controller parameter of the design (repeatable): the funnel w1, w2, w3, the reference "
                        "yr_amplitude, yr_frequency, ..., or any design value, which then stays as given")
    d.add_argument("--stop", type=float, default=20.0, metavar="T", help="horizon of the search and the scenario, s "
                                                                          "(default 20)")
    d.add_argument("--draws", type=int, default=16, metavar="N", help="hysteresis draws per candidate (default 16)")
    d.add_argument("--seed", type=int, default=1, help="seed of the draws (default 1)")
    d.add_argument("--workers", type=int, metavar="N", help="processes (default: the cores)")
    d.add_argument("--force", action="store_true", help="replace an existing --out file")
    d.add_argument("--quiet", action="store_true", help="print nothing")
    d.set_defaults(func=command)


def _settings(texts: list[str]) -> dict:
    out = {}
    for text in texts:
        name, value = parse_set(text)
        instance, _, parameter = name.partition(".")
        if instance != "controller" or not parameter:
            raise InputError(f"--set {text}: pptc design takes controller.NAME=VALUE (the design's parameters)")
        out[parameter] = value
    return out


def command(args) -> int:
    import math
    from pathlib import Path

    from ..designer import design

    settings = _settings(args.set)
    if not (math.isfinite(args.stop) and 0.01 <= args.stop <= 1e4):
        raise InputError(f"--stop {args.stop}: must be in [0.01, 10000] s (at least 10 of the longest step tried)")
    if not 1 <= args.draws <= 256:
        raise InputError(f"--draws {args.draws}: must be in 1..256")
    if args.workers is not None and not 1 <= args.workers <= 256:
        raise InputError(f"--workers {args.workers}: must be in 1..256")
    out = Path(args.out)
    if out.exists() and not args.force:
        raise InputError(f"--out {out}: exists (use --force to replace it)")
    if out.suffix != ".toml":
        raise InputError(f"--out {out}: a scenario file ends in .toml")
    log = (lambda *_: None) if args.quiet else print
    result = design(args.plant, out, settings, stop=args.stop, draws=args.draws, seed=args.seed,
                    workers=args.workers, log=log)
    return EXIT_OK if result.held == result.points else 3
