"""The DRL-VO paper's published results (Xie & Dames, T-RO 2023, Tables II-IV), as data.

Columns: table (``densities`` = Table II, lobby at 5-55 pedestrians; ``environments25`` /
``environments35`` = Tables III and IV, five worlds at 25 / 35 pedestrians), world,
pedestrians, method, success_rate, avg_time_s, avg_length_m, avg_speed_mps. An empty cell is
a '-' in the paper (the method never reached a goal there).

:func:`paper_rows` reads them; :data:`TABLES` lists the configurations that ``navkit
reproduce`` runs; :data:`METHOD_NAMES` maps the paper's method names to navkit planner names.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from typing import Any

_CSV = """\
table,world,pedestrians,method,success_rate,avg_time_s,avg_length_m,avg_speed_mps
densities,lobby,5,DWA,0.93,12.10,5.08,0.42
densities,lobby,5,CNN,,,,
densities,lobby,5,A1-RD,,,,
densities,lobby,5,A1-RC,0.91,14.11,6.14,0.44
densities,lobby,5,DRL,0.84,13.22,6.08,0.46
densities,lobby,5,DRL-VO,0.94,11.41,5.28,0.46
densities,lobby,15,DWA,0.94,12.21,5.09,0.42
densities,lobby,15,CNN,,,,
densities,lobby,15,A1-RD,0.94,15.69,5.78,0.37
densities,lobby,15,A1-RC,0.94,14.36,6.40,0.45
densities,lobby,15,DRL,0.80,13.66,6.24,0.46
densities,lobby,15,DRL-VO,0.95,11.34,5.26,0.46
densities,lobby,25,DWA,0.82,13.49,5.12,0.38
densities,lobby,25,CNN,0.80,19.31,6.16,0.32
densities,lobby,25,A1-RD,0.90,17.87,6.07,0.34
densities,lobby,25,A1-RC,0.88,14.18,6.26,0.44
densities,lobby,25,DRL,0.81,13.73,6.24,0.45
densities,lobby,25,DRL-VO,0.92,11.37,5.29,0.47
densities,lobby,35,DWA,0.82,14.18,5.15,0.36
densities,lobby,35,CNN,0.81,14.30,5.40,0.38
densities,lobby,35,A1-RD,0.86,17.82,6.06,0.34
densities,lobby,35,A1-RC,0.77,16.81,6.89,0.41
densities,lobby,35,DRL,0.75,14.30,6.46,0.45
densities,lobby,35,DRL-VO,0.88,11.42,5.31,0.46
densities,lobby,45,DWA,0.77,15.39,5.16,0.34
densities,lobby,45,CNN,0.79,16.65,5.62,0.34
densities,lobby,45,A1-RD,0.76,23.16,6.61,0.29
densities,lobby,45,A1-RC,0.77,14.65,6.28,0.43
densities,lobby,45,DRL,0.69,13.96,6.41,0.46
densities,lobby,45,DRL-VO,0.81,11.65,5.37,0.46
densities,lobby,55,DWA,0.67,16.05,5.22,0.33
densities,lobby,55,CNN,0.70,19.13,5.94,0.31
densities,lobby,55,A1-RD,0.67,26.90,6.58,0.25
densities,lobby,55,A1-RC,0.66,16.36,6.73,0.41
densities,lobby,55,DRL,0.60,13.39,6.13,0.46
densities,lobby,55,DRL-VO,0.79,11.76,5.39,0.46
environments25,lobby,25,DWA,0.82,13.49,5.12,0.38
environments25,lobby,25,CNN,0.80,19.31,6.16,0.32
environments25,lobby,25,A1-RD,0.90,17.87,6.07,0.34
environments25,lobby,25,A1-RC,0.88,14.18,6.26,0.44
environments25,lobby,25,DRL,0.81,13.73,6.24,0.45
environments25,lobby,25,DRL-VO,0.92,11.37,5.29,0.47
environments25,autolab,25,DWA,0.88,13.50,5.47,0.41
environments25,autolab,25,CNN,0.78,21.59,6.61,0.31
environments25,autolab,25,A1-RD,0.88,18.92,6.54,0.35
environments25,autolab,25,A1-RC,0.77,15.63,7.35,0.43
environments25,autolab,25,DRL,0.75,15.66,7.03,0.45
environments25,autolab,25,DRL-VO,0.91,12.79,5.97,0.47
environments25,cumberland,25,DWA,0.78,15.16,5.53,0.37
environments25,cumberland,25,CNN,0.63,27.80,7.73,0.28
environments25,cumberland,25,A1-RD,0.91,17.47,6.63,0.38
environments25,cumberland,25,A1-RC,0.81,16.31,6.93,0.43
environments25,cumberland,25,DRL,0.66,14.28,6.38,0.45
environments25,cumberland,25,DRL-VO,0.87,12.42,5.78,0.47
environments25,freiburg,25,DWA,0.83,13.90,5.75,0.41
environments25,freiburg,25,CNN,0.48,30.38,8.30,0.27
environments25,freiburg,25,A1-RD,0.81,17.95,6.61,0.37
environments25,freiburg,25,A1-RC,0.74,17.06,7.35,0.43
environments25,freiburg,25,DRL,0.53,15.68,7.06,0.45
environments25,freiburg,25,DRL-VO,0.84,12.98,5.93,0.46
environments25,square,25,DWA,0.94,19.62,8.48,0.43
environments25,square,25,CNN,0.65,53.35,14.72,0.28
environments25,square,25,A1-RD,0.95,21.39,9.05,0.42
environments25,square,25,A1-RC,0.89,21.44,9.74,0.45
environments25,square,25,DRL,0.83,22.62,10.77,0.48
environments25,square,25,DRL-VO,0.86,18.19,8.61,0.47
environments35,lobby,35,DWA,0.82,14.18,5.15,0.36
environments35,lobby,35,CNN,0.81,14.30,5.40,0.38
environments35,lobby,35,A1-RD,0.86,17.82,6.06,0.34
environments35,lobby,35,A1-RC,0.77,16.81,6.89,0.41
environments35,lobby,35,DRL,0.75,14.30,6.46,0.45
environments35,lobby,35,DRL-VO,0.88,11.42,5.31,0.46
environments35,autolab,35,DWA,0.81,16.52,5.55,0.34
environments35,autolab,35,CNN,0.68,22.73,6.65,0.29
environments35,autolab,35,A1-RD,,,,
environments35,autolab,35,A1-RC,0.73,17.11,6.93,0.41
environments35,autolab,35,DRL,0.59,14.40,7.01,0.46
environments35,autolab,35,DRL-VO,0.84,12.88,5.98,0.46
environments35,cumberland,35,DWA,0.74,16.28,5.57,0.34
environments35,cumberland,35,CNN,0.60,24.25,7.08,0.29
environments35,cumberland,35,A1-RD,0.88,18.04,6.69,0.37
environments35,cumberland,35,A1-RC,0.77,15.37,6.66,0.43
environments35,cumberland,35,DRL,0.56,15.79,6.97,0.44
environments35,cumberland,35,DRL-VO,0.78,12.62,5.84,0.46
environments35,freiburg,35,DWA,0.70,18.15,5.78,0.32
environments35,freiburg,35,CNN,0.57,20.09,6.66,0.33
environments35,freiburg,35,A1-RD,,,,
environments35,freiburg,35,A1-RC,0.65,17.11,6.93,0.41
environments35,freiburg,35,DRL,0.39,18.21,7.61,0.42
environments35,freiburg,35,DRL-VO,0.76,13.37,6.16,0.46
environments35,square,35,DWA,0.93,19.81,8.51,0.43
environments35,square,35,CNN,0.85,23.81,9.23,0.39
environments35,square,35,A1-RD,0.96,21.85,9.06,0.41
environments35,square,35,A1-RC,0.89,21.29,9.67,0.45
environments35,square,35,DRL,0.86,21.48,10.27,0.48
environments35,square,35,DRL-VO,0.87,18.32,8.66,0.47
"""

#: The paper's methods and the navkit planner that implements each (when there is one).
METHOD_NAMES = {"DWA": "dwa", "CNN": "cnn", "A1-RD": "a1-rd", "A1-RC": "a1-rc", "DRL": "drl",
                "DRL-VO": "drlvo"}

#: The tables of the paper: name -> (title, [(world, pedestrians), ...]).
TABLES: dict[str, tuple[str, list[tuple[str, int]]]] = {
    "densities": ("Table II: lobby world, crowd densities",
                  [("lobby", n) for n in (5, 15, 25, 35, 45, 55)]),
    "environments25": ("Table III: five worlds, 25 pedestrians",
                       [(w, 25) for w in ("lobby", "autolab", "cumberland", "freiburg",
                                          "square")]),
    "environments35": ("Table IV: five worlds, 35 pedestrians",
                       [(w, 35) for w in ("lobby", "autolab", "cumberland", "freiburg",
                                          "square")]),
}

#: Fig. 6 (velocity histograms): lobby with 35 pedestrians.
FIGURE6 = ("lobby", 35)


def _num(s: str) -> float | None:
    return float(s) if s.strip() else None


def paper_rows() -> list[dict[str, Any]]:
    """Every row of the paper's tables (numbers as floats, '-' cells as None)."""
    out = []
    for r in csv.DictReader(io.StringIO(_CSV)):
        out.append({"table": r["table"], "world": r["world"], "peds": int(r["pedestrians"]),
                    "method": r["method"], "success_rate": _num(r["success_rate"]),
                    "avg_time_s": _num(r["avg_time_s"]), "avg_length_m": _num(r["avg_length_m"]),
                    "avg_speed_mps": _num(r["avg_speed_mps"])})
    return out


def paper_configurations(tables: Sequence[str] | None = None) -> list[tuple[str, int]]:
    """Every distinct (world, pedestrians) of Tables II-IV (or of the named ``tables``, keys
    of :data:`TABLES`), in table order. An unknown table name raises ValueError."""
    names = list(TABLES) if not tables else list(tables)
    for t in names:
        if t not in TABLES:
            raise ValueError(f"unknown table {t!r}; choose from {', '.join(TABLES)}")
    seen: list[tuple[str, int]] = []
    for t in names:
        for c in TABLES[t][1]:
            if c not in seen:
                seen.append(c)
    return seen


__all__ = ["FIGURE6", "METHOD_NAMES", "TABLES", "paper_configurations", "paper_rows"]
