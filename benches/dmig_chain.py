#!/usr/bin/env python3
"""Writes a DMIG punch of a spring chain, for timing the punch reader.

    python3 benches/dmig_chain.py GRIDS FILE.pch

GRIDS grids x 3 components; each DOF tied to the next by 1e7 N/m and to ground by 1e5 N/m
(symmetric positive definite, banded); large-field double precision, symmetric form, lower
triangle. A mechanism reading it names rollers 1:1..4:1 (along), 1:3..4:3 (normal) and
actuators 5:1, 6:1 (see benches/README.md).
"""
import sys

grids, path = int(sys.argv[1]), sys.argv[2]
dofs = [(g, c) for g in range(1, grids + 1) for c in (1, 2, 3)]
k, k0 = 1.0e7, 1.0e5


def d(v):
    return f"{v:.9E}".replace("E", "D").rjust(16)


lines = [
    f"$ {len(dofs)}-DOF spring chain, N/m: each DOF tied to the next (1e7) and to ground (1e5)",
    "DMIG    KAAX           0       6       2       0",
]
for j, (g, c) in enumerate(dofs):
    lines.append(f"DMIG*   KAAX            {g:>16}{c:>16}")
    rows = [(g, c, 2 * k + k0)]
    if j + 1 < len(dofs):
        rows.append((*dofs[j + 1], -k))
    for gi, ci, v in rows:
        lines.append(f"*       {gi:>16}{ci:>16}{d(v)}")
with open(path, "w") as f:
    f.write("\n".join(lines) + "\n")
