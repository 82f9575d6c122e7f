"""The fixed parts of the world: the table, the bin cleared objects go
into, and the floor under the table (``table/``, ``bin/``, ``floor/``)."""

from dimensions import (
    BIN_FLOOR_M,
    BIN_OUTER_SIZE_M,
    BIN_WALL_M,
    BIN_WELD_XYZ,
    TABLE_TOP_SIZE_M,
    TABLE_TOP_Z_M,
)

from .pieces import (
    HEADER,
    POINT_DISSIPATION,
    POINT_STIFFNESS,
    TABLE_COLOUR,
    Piece,
    fmt,
    fmts,
    link_xml,
)

# ----------------------------------------------------------------------------
# The table.
# ----------------------------------------------------------------------------

TABLE_TOP_Z = TABLE_TOP_Z_M
TABLE_TOP_SIZE = TABLE_TOP_SIZE_M
TABLE_LEG = 0.05


def table_sdf():
    sx, sy, sz = TABLE_TOP_SIZE
    leg_h = TABLE_TOP_Z - sz
    pieces = [Piece("top", ("box", TABLE_TOP_SIZE),
                    (0, 0, TABLE_TOP_Z - sz / 2), rgba=TABLE_COLOUR, mu=0.8,
                    hydro="rigid", stiffness=POINT_STIFFNESS,
                    dissipation=POINT_DISSIPATION)]
    k = 0
    for ix in (-1, 1):
        for iy in (-1, 1):
            k += 1
            pieces.append(Piece(
                f"leg{k}", ("box", (TABLE_LEG, TABLE_LEG, leg_h)),
                (ix * (sx / 2 - 0.05), iy * (sy / 2 - 0.05), leg_h / 2),
                rgba=(0.55, 0.55, 0.56, 1.0), mu=0.8))
    out = HEADER
    out += f"""<!--
  table: light warm-grey table. Top {fmt(sx)} m (x, depth) x {fmt(sy)} m
  (y, width) x {fmt(sz)} m, top surface {fmt(TABLE_TOP_Z)} m above the floor,
  four legs, friction 0.8.

  Model origin: on the floor, below the centre of the top. Frame
  `table_top_center`: centre of the top surface, z up.

  Intended weld (robot `base` at the world origin, robot facing +x):
      X_W_table = translation (0.75, 0.20, 0)
  which puts the top at x 0.45 .. 1.05 m (front edge 0.45 m in front of the
  robot base) and y -0.40 .. 0.80 m, covering the left arm's object region
  x 0.55-0.8 m, y 0-0.4 m. (The top is 0.6 m deep so that its front edge can
  be 0.45 m from the base with its centre at x = 0.75 m.)
-->
"""
    out += '<sdf version="1.10" xmlns:drake="http://drake.mit.edu">\n'
    out += '  <model name="table">\n'
    out += link_xml("table", pieces, 20.0)
    out += ('    <frame name="table_top_center" attached_to="table">\n'
            f'      <pose relative_to="table">0 0 {fmt(TABLE_TOP_Z)} 0 0 0'
            "</pose>\n"
            "    </frame>\n")
    out += "  </model>\n</sdf>\n"
    return out


# ----------------------------------------------------------------------------
# The bin that cleared objects are dropped into.
# ----------------------------------------------------------------------------

BIN_OUTER_SIZE = BIN_OUTER_SIZE_M
BIN_WALL = BIN_WALL_M
BIN_FLOOR = BIN_FLOOR_M
BIN_COLOUR = (0.20, 0.42, 0.30, 1.0)  # dark green plastic
# What objects land on when dropped: the bin and the floor are compliant.
# Our objects are rigid, so against a rigid surface a falling 12 g pen had
# only point contact (1e5 N/m, stiffer than a 4 ms step can follow) and
# was flung out of the bin in 2 of 12 drops.
SOFT_SURFACE_HYDRO = {"modulus": 1.0e7, "dissipation": 2.0}
BIN_MASS = 0.6
# The intended weld, BIN_WELD_XYZ (models/dimensions.py): 15 cm from the
# largest object centre the scenarios draw (y 0.30 m), within the left arm's
# reach from above.

def bin_pieces():
    sx, sy, sz = BIN_OUTER_SIZE
    t, f = BIN_WALL, BIN_FLOOR
    wall = {"rgba": BIN_COLOUR, "mu": 0.6, "hydro": SOFT_SURFACE_HYDRO,
            "stiffness": POINT_STIFFNESS, "dissipation": POINT_DISSIPATION}
    h = sz - f  # walls stand on the floor plate
    return [
        Piece("floor", ("box", (sx, sy, f)), (0, 0, f / 2), **wall),
        Piece("wall_front", ("box", (t, sy, h)), (-(sx - t) / 2, 0, f + h / 2), **wall),
        Piece("wall_back", ("box", (t, sy, h)), ((sx - t) / 2, 0, f + h / 2), **wall),
        Piece("wall_right", ("box", (sx - 2 * t, t, h)), (0, -(sy - t) / 2, f + h / 2),
              **wall),
        Piece("wall_left", ("box", (sx - 2 * t, t, h)), (0, (sy - t) / 2, f + h / 2),
              **wall),
    ]


def bin_sdf():
    sx, sy, sz = BIN_OUTER_SIZE
    t = BIN_WALL
    out = HEADER
    out += f"""<!--
  bin: a box open at the top that cleared objects are dropped into.
  Outside {fmt(sx)} m (x) x {fmt(sy)} m (y) x {fmt(sz)} m (z), walls
  {fmt(t)} m thick, floor {fmt(BIN_FLOOR)} m (inside {fmt(sx - 2 * t)} x {fmt(sy - 2 * t)} x
  {fmt(sz - BIN_FLOOR)} m),
  compliant hydroelastic collision ({SOFT_SURFACE_HYDRO['modulus']:.0e} Pa), friction 0.6.

  Model origin: centre of the bottom face. Frames `bin_floor_center`
  (centre of the inside floor, z up) and `bin_opening_center` (centre of
  the open top, at the rim's height).

  Weld it (link `bin`) to the world. Intended weld (robot `base` at the
  world origin, table welded as table.sdf says):
      X_W_bin = translation ({fmts(BIN_WELD_XYZ)})
  on the table top beside the object region (x 0.55-0.8 m, y 0-0.4 m):
  outside x {fmt(BIN_WELD_XYZ[0] - sx / 2)} .. {fmt(BIN_WELD_XYZ[0] + sx / 2)} m,
  y {fmt(BIN_WELD_XYZ[1] - sy / 2)} .. {fmt(BIN_WELD_XYZ[1] + sy / 2)} m.
-->
"""
    out += '<sdf version="1.10" xmlns:drake="http://drake.mit.edu">\n'
    out += '  <model name="bin">\n'
    out += link_xml("bin", bin_pieces(), BIN_MASS)
    out += ('    <frame name="bin_floor_center" attached_to="bin">\n'
            f'      <pose relative_to="bin">0 0 {fmt(BIN_FLOOR)} 0 0 0</pose>\n'
            "    </frame>\n"
            '    <frame name="bin_opening_center" attached_to="bin">\n'
            f'      <pose relative_to="bin">0 0 {fmt(sz)} 0 0 0</pose>\n'
            "    </frame>\n")
    out += "  </model>\n</sdf>\n"
    return out


# ----------------------------------------------------------------------------
# The floor, for scenes where objects may fall off the table.
# ----------------------------------------------------------------------------

FLOOR_SIZE = (4.0, 4.0, 0.10)
FLOOR_COLOUR = (0.45, 0.45, 0.47, 1.0)


def floor_sdf():
    sx, sy, sz = FLOOR_SIZE
    piece = Piece("floor", ("box", FLOOR_SIZE), (0, 0, -sz / 2), rgba=FLOOR_COLOUR, mu=0.8,
                  hydro=SOFT_SURFACE_HYDRO, stiffness=POINT_STIFFNESS,
                  dissipation=POINT_DISSIPATION)
    out = HEADER
    out += f"""<!--
  floor: a grey slab {fmt(sx)} m x {fmt(sy)} m, its top at the model origin,
  compliant hydroelastic collision ({SOFT_SURFACE_HYDRO['modulus']:.0e} Pa), friction 0.8. Weld it
  (link `floor`) at the
  world origin: an object knocked off the table lands on it instead of
  falling without end.
-->
"""
    out += '<sdf version="1.10" xmlns:drake="http://drake.mit.edu">\n'
    out += '  <model name="floor">\n'
    out += link_xml("floor", [piece], 100.0)
    out += "  </model>\n</sdf>\n"
    return out
