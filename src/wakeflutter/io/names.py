"""The documented table of column and variable names, by role.

A column's role is found from its *name*, never from its position: the header is
normalised (units in brackets dropped, lower case, separators ``: _ - . space`` removed,
so ``Points:0``, ``points_0`` and ``POINTS 0`` are one name) and looked up below. The
table is docs/inputs.md's "column roles"; an unknown header is an error listing what was
found, and ``x_variable=`` … ``v_variable=`` name the columns explicitly.
"""

from __future__ import annotations

import re

# netCDF variable names tried in this order (after axis and standard_name attributes)
X_NAMES = ("x", "X", "xc", "x_coordinate", "Points:0", "Points_0", "points_0", "ccx", "Cx",
           "C:0", "C_0", "coord_x", "x_D")
Y_NAMES = ("y", "Y", "yc", "y_coordinate", "Points:1", "Points_1", "points_1", "ccy", "Cy",
           "C:1", "C_1", "coord_y", "y_D")
U_NAMES = ("phi_x", "u", "U", "Ux", "U_x", "U:0", "U_0", "UMean_0", "UMean:0", "UMean_x",
           "UMeanx", "velocity_n", "vx", "Vx", "u_mean", "U_mean", "velocity_x", "VelocityX")
V_NAMES = ("phi_y", "v", "V", "Uy", "U_y", "U:1", "U_1", "UMean_1", "UMean:1", "UMean_y",
           "UMeany", "velocity_s", "vy", "Vy", "v_mean", "V_mean", "velocity_y", "VelocityY")
U_STANDARD = ("x_wind", "sea_water_x_velocity", "eastward_wind", "eastward_sea_water_velocity",
              "x_velocity")
V_STANDARD = ("y_wind", "sea_water_y_velocity", "northward_wind",
              "northward_sea_water_velocity", "y_velocity")

#: role -> normalised header names (see :func:`normalise`), in order of preference (a
#: mean such as ``UMean`` before an instantaneous ``U``).
#: ``valid``: non-zero means a valid sample (ParaView ``vtkValidPointMask``, DaVis
#: ``isValid``, PIVlab ``vector type`` where 0 is a masked vector).
COLUMN_ROLES: dict[str, tuple[str, ...]] = {
    "x": ("x", "xc", "xcoordinate", "points0", "ccx", "cx", "c0", "coordx", "xd", "xcoord",
          "xposition"),
    "y": ("y", "yc", "ycoordinate", "points1", "ccy", "cy", "c1", "coordy", "yd", "ycoord",
          "yposition"),
    "z": ("z", "zc", "zcoordinate", "points2", "ccz", "cz", "c2", "coordz", "zcoord",
          "zposition"),
    "u": ("phix", "umean0", "umeanx", "umean", "meanu", "uavg0", "uavg", "meanvx", "u", "ux",
          "u0", "vx", "velocityx", "xvelocity", "velocityn"),
    "v": ("phiy", "umean1", "umeany", "vmean", "meanv", "uavg1", "vavg", "meanvy", "v", "uy",
          "u1", "vy", "velocityy", "yvelocity", "velocitys"),
    "valid": ("vtkvalidpointmask", "isvalid", "valid", "validmask", "vectortype",
              "typevector", "vectorstatus"),
}


def split_unit(header: str) -> tuple[str, str | None]:
    """``'x [mm]'`` / ``'x (mm)'`` -> ``('x', 'mm')``; no unit -> ``(name, None)``. The
    unit is the last bracketed group, which may hold brackets of its own
    (``'psd_u [m2 s-2 (rad/s)-1]'``)."""
    s = header.strip()
    close = s[-1:]
    if close in ("]", ")"):
        opener, depth = "[" if close == "]" else "(", 0
        for i in range(len(s) - 1, -1, -1):
            depth += (s[i] == close) - (s[i] == opener)
            if depth == 0:
                return s[:i].strip(), s[i + 1:-1].strip()
    return s, None


def normalise(header: str) -> str:
    """The lookup key of a header: unit dropped, lower case, separators removed."""
    name = split_unit(str(header).strip().strip('"').strip("'"))[0]
    return re.sub(r"[\s:_\-.\"']+", "", name).lower()


def find_role(headers, role: str):
    """The first header (original spelling) holding ``role``, or None."""
    keys = {}
    for h in headers:
        keys.setdefault(normalise(h), h)
    return next((keys[n] for n in COLUMN_ROLES[role] if n in keys), None)
