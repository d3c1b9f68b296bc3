"""Print the README's table of example results from run folders' summary.json files.

Usage: python bench/summary_table.py runs/example1 runs/example2 runs/example3
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def main(argv=None) -> None:
    folders = [Path(p) for p in (argv if argv is not None else sys.argv[1:])]
    print("| scenario | loop | status | max abs(e1)/edge | RMS e1, last 10 s | max abs(v) | max abs(aleph) | "
          "v total variation /s | v dominant frequency | loop wall time |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for folder in folders:
        s = json.loads((folder / "summary.json").read_text())
        for label, m in s["loops"].items():
            print(f"| {s['scenario']} | {label} | {s['status']} | {m['max_bound_ratio']:.3f} | "
                  f"{m['rms_e1_last_10s']:.3g} | {m['max_abs_v']:.3g} | {m['max_abs_aleph']:.3g} | "
                  f"{m['v_total_variation_per_s']:.3g} | {m['v_dominant_frequency_hz']:.3g} Hz | {s['wall_s']:.2f} s |")


if __name__ == "__main__":
    main()
