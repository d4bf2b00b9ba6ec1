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


Vec3 = tuple[float, float, float]


class CountsScale:
    """A box's counts to SI: counts ÷ counts per unit (its configuration) × the unit in SI."""

    def __init__(
        self, per_force: float, per_torque: float, force_units: str, torque_units: str
    ) -> None:
        self._pf, self._uf = per_force, FORCE_TO_N[force_units]
        self._pt, self._ut = per_torque, TORQUE_TO_NM[torque_units]

    def wrench(self, c: tuple[int, ...]) -> tuple[Vec3, Vec3]:
        """(force in N, torque in N·m) of the six counts Fx, Fy, Fz, Tx, Ty, Tz."""
        pf, uf, pt, ut = self._pf, self._uf, self._pt, self._ut
        return ((c[0] / pf * uf, c[1] / pf * uf, c[2] / pf * uf),
                (c[3] / pt * ut, c[4] / pt * ut, c[5] / pt * ut))  # fmt: skip
