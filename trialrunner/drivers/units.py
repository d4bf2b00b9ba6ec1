"""Force and torque unit factors to SI (N, N·m), for the units ATI boxes can be set to.

Exact conversion factors: 1 lbf = 4.4482216152605 N (international avoirdupois
pound × standard gravity), 1 kgf = 9.80665 N, 1 in = 0.0254 m, 1 ft = 0.3048 m.
Unit codes of the Net CAN OEM (opcode 0x8) follow ATI's manual 9610-05-1030 as
reproduced by public drivers: force 1 lbf, 2 N, 3 klbf, 4 kN, 5 kgf, 6 gf; torque
1 lbf·in, 2 lbf·ft, 3 N·m, 4 N·mm, 5 kgf·cm, 6 kN·m.
"""

from __future__ import annotations

LBF = 4.4482216152605
KGF = 9.80665

FORCE_TO_N: dict[str, float] = {
    "N": 1.0,
    "lbf": LBF,
    "kN": 1000.0,
    "klbf": 1000.0 * LBF,
    "kgf": KGF,
    "gf": KGF / 1000.0,
}
TORQUE_TO_NM: dict[str, float] = {
    "N-m": 1.0,
    "N-mm": 0.001,
    "lbf-in": LBF * 0.0254,
    "lbf-ft": LBF * 0.3048,
    "kN-m": 1000.0,
    "kgf-cm": KGF * 0.01,
}
FORCE_CODES: dict[int, str] = {1: "lbf", 2: "N", 3: "klbf", 4: "kN", 5: "kgf", 6: "gf"}
TORQUE_CODES: dict[int, str] = {
    1: "lbf-in",
    2: "lbf-ft",
    3: "N-m",
    4: "N-mm",
    5: "kgf-cm",
    6: "kN-m",
}
