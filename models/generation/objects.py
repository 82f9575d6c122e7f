"""The 13 objects of the paper: a recipe of pieces each, their table
(``OBJECTS``: mass, documented size range, colour contrast, the pieces a
gripper takes) and the files they make (``objects/<name>.sdf``,
``objects/objects.yaml``)."""

import math

from .pieces import (
    HEADER,
    PI,
    POINT_DISSIPATION,
    POINT_STIFFNESS,
    TABLE_COLOUR,
    Piece,
    bounds,
    cyl_x,
    cyl_y,
    fmt,
    fmts,
    link_xml,
)

# ----------------------------------------------------------------------------
# The objects.
# ----------------------------------------------------------------------------

STEEL = (0.60, 0.61, 0.64, 1.0)
DARK_STEEL = (0.30, 0.30, 0.33, 1.0)
BLACK = (0.06, 0.06, 0.07, 1.0)


def B(name, size, xyz, rpy=(0, 0, 0), **kw):
    return Piece(name, ("box", tuple(size)), xyz, rpy, **kw)


def tape_pieces():
    n, r_in, r_out, h = 16, 0.0375, 0.05, 0.03
    t = r_out - r_in
    w = 2 * r_out * math.tan(PI / n) + 0.0002
    out = []
    for k in range(n):
        a = 2 * PI * k / n
        rc = (r_in + r_out) / 2
        out.append(B(f"seg{k:02d}", (t, w, h),
                     (rc * math.cos(a), rc * math.sin(a), h / 2), (0, 0, a),
                     rgba=(0.83, 0.80, 0.74, 1.0), mu=0.9))
    return out


def screwdriver_pieces():
    yellow = (0.95, 0.72, 0.08, 1.0)
    return [
        cyl_x("handle", 0.015, -0.100, -0.012, yellow, rho=450, mu=1.0),
        cyl_x("collar", 0.011, -0.012, 0.0, BLACK, rho=1100, mu=0.9),
        cyl_x("shaft", 0.003, 0.0, 0.092, STEEL, rho=7800, mu=0.8),
        B("tip", (0.008, 0.0065, 0.0012), (0.096, 0, 0), rgba=STEEL,
          rho=7800, mu=0.8),
    ]


def glue_pieces():
    purple = (0.45, 0.20, 0.65, 1.0)
    return [
        cyl_x("tube", 0.0125, -0.05, 0.024, purple, mu=0.9),
        cyl_x("cap", 0.0125, 0.025, 0.05, (0.30, 0.10, 0.45, 1.0), mu=0.9),
        cyl_x("ring", 0.0122, 0.024, 0.025, (0.95, 0.95, 0.95, 1.0), mu=0.9),
    ]


def mouse_pieces():
    body = (0.12, 0.12, 0.13, 1.0)
    return [
        B("sole", (0.09, 0.05, 0.006), (0, 0, 0.003),
          rgba=(0.25, 0.25, 0.27, 1.0), mu=0.9),
        Piece("shell", ("ellipsoid", (0.055, 0.03, 0.0175)), (0, 0, 0.0175),
              rgba=body, mu=0.9),
        cyl_y("wheel", 0.006, 0.006, (0.028, 0, 0.029),
              (0.45, 0.45, 0.47, 1.0), mu=0.9),
    ]


def pliers_pieces():
    red = (0.80, 0.10, 0.10, 1.0)
    ang = math.atan2(0.024, 0.11)
    out = [
        B("jaw_tip", (0.022, 0.012, 0.010), (0.081, 0, 0.005), rgba=STEEL,
          rho=7800, mu=0.8),
        B("jaw_base", (0.026, 0.020, 0.010), (0.057, 0, 0.005), rgba=STEEL,
          rho=7800, mu=0.8),
        B("pivot", (0.030, 0.026, 0.012), (0.030, 0, 0.006), rgba=STEEL,
          rho=7800, mu=0.8),
    ]
    for s, nm in ((1, "l"), (-1, "r")):
        out.append(B(f"handle_{nm}", (0.112, 0.011, 0.010),
                     (-0.035, s * 0.018, 0.005), (0, 0, -s * ang),
                     rgba=STEEL, rho=7800, mu=0.8))
        # Rubber grip over the outer 0.075 m of each handle.
        gx = -0.035 - 0.0185
        out.append(B(f"grip_{nm}", (0.075, 0.014, 0.013),
                     (gx, s * (0.018 + 0.0185 * math.tan(ang)), 0.0065),
                     (0, 0, -s * ang), rgba=red, rho=1100, mu=1.0))
    return out


def scissors_pieces():
    blue = (0.10, 0.35, 0.80, 1.0)
    out = [
        # Black-coated blades: bare steel (STEEL) is within 0.2 of the
        # table's colour, and 3 mm blades are below the Kinect's depth
        # resolution, so no camera would see them; coated blades are common.
        B("blade_lower", (0.095, 0.014, 0.003), (0.045, 0.003, 0.0015),
          rgba=DARK_STEEL, rho=7800, mu=0.8),
        B("blade_upper", (0.095, 0.014, 0.003), (0.045, -0.003, 0.0045),
          rgba=DARK_STEEL, rho=7800, mu=0.8),
        Piece("screw", ("cylinder", 0.005, 0.008), (0.004, 0, 0.004),
              rgba=DARK_STEEL, rho=7800, mu=0.8),
    ]
    # Two finger loops (rectangular rings of four bars each) and shanks.
    ox, oy, bar, th = 0.045, 0.032, 0.006, 0.007
    for s, nm in ((1, "l"), (-1, "r")):
        cx, cy = -0.0575, s * 0.0195
        out += [
            B(f"loop_{nm}_front", (bar, oy, th), (cx + (ox - bar) / 2, cy,
                                                  th / 2), rgba=blue,
              rho=1200, mu=0.9),
            B(f"loop_{nm}_back", (bar, oy, th), (cx - (ox - bar) / 2, cy,
                                                 th / 2), rgba=blue,
              rho=1200, mu=0.9),
            B(f"loop_{nm}_inner", (ox - 2 * bar, bar, th),
              (cx, cy - s * (oy - bar) / 2, th / 2), rgba=blue, rho=1200,
              mu=0.9),
            B(f"loop_{nm}_outer", (ox - 2 * bar, bar, th),
              (cx, cy + s * (oy - bar) / 2, th / 2), rgba=blue, rho=1200,
              mu=0.9),
            B(f"shank_{nm}", (0.034, 0.008, 0.006), (-0.018, s * 0.006,
                                                     0.003),
              (0, 0, -s * 0.25), rgba=blue, rho=1200, mu=0.9),
        ]
    return out


def stapler_pieces():
    # Light grey: one of the two low-contrast objects.
    base = (0.66, 0.66, 0.66, 1.0)
    top = (0.72, 0.72, 0.72, 1.0)
    return [
        B("base", (0.15, 0.04, 0.010), (0, 0, 0.005), rgba=base, mu=0.9),
        B("hinge", (0.030, 0.040, 0.020), (-0.060, 0, 0.020), rgba=base,
          mu=0.9),
        B("arm", (0.145, 0.036, 0.020), (-0.0025, 0, 0.040), rgba=top,
          mu=0.9),
    ]


def flashlight_pieces():
    blue = (0.10, 0.15, 0.45, 1.0)
    return [
        cyl_x("body", 0.015, -0.075, 0.035, blue, mu=0.9),
        cyl_x("head", 0.020, 0.035, 0.074, BLACK, mu=0.9),
        cyl_x("lens", 0.016, 0.074, 0.076, (0.95, 0.93, 0.70, 1.0), mu=0.9),
    ]


def clip_pieces():
    black = (0.05, 0.05, 0.05, 1.0)
    silver = (0.75, 0.75, 0.78, 1.0)
    w, t = 0.05, 0.002
    # Cross-section in (y, z): bottom plate on the table, spine at the back
    # (y = -0.016), top plate sloping down to the jaws at y = +0.016, which
    # are nearly closed (a ~1 mm gap). The inside of the prism is hollow.
    y0, y1, zs, zj = -0.016, 0.016, 0.021, 0.0042
    L = math.hypot(y1 - y0, zs - zj)
    phi = -math.atan2(zs - zj, y1 - y0)
    out = [
        B("bottom", (w, y1 - y0, t), (0, 0, t / 2), rgba=black, mu=0.9),
        B("spine", (w, t, zs + t / 2), (0, y0 - t / 2, (zs + t / 2) / 2),
          rgba=black, mu=0.9),
        B("top", (w, L, t), (0, (y0 + y1) / 2, (zs + zj) / 2), (phi, 0, 0),
          rgba=black, mu=0.9),
    ]
    # Wire handles folded back over the spine: U-shapes of thin bars.
    d, hl, hw = 0.0025, 0.024, 0.036
    for nm, z in (("lower", d / 2), ("upper", zs - d / 2)):
        for s, side in ((1, "a"), (-1, "b")):
            out.append(B(f"{nm}_wire_{side}", (d, hl, d),
                         (s * (hw - d) / 2, y0 - t - hl / 2 + 0.002, z),
                         rgba=silver, rho=3.0, mu=0.8))
        out.append(B(f"{nm}_wire_end", (hw, d, d),
                     (0, y0 - t - hl + 0.002 + d / 2, z), rgba=silver,
                     rho=3.0, mu=0.8))
    return out


def pen_pieces():
    blue = (0.05, 0.20, 0.75, 1.0)
    return [
        cyl_x("barrel", 0.0055, -0.070, 0.055, blue, mu=0.9),
        cyl_x("tip", 0.003, 0.055, 0.070, (0.15, 0.15, 0.15, 1.0), mu=0.9),
        B("clip", (0.040, 0.003, 0.0025), (-0.045, 0, 0.0055 + 0.00125),
          rgba=(0.75, 0.75, 0.78, 1.0), mu=0.9),
    ]


def wrench_pieces():
    col = (0.28, 0.28, 0.31, 1.0)
    return [
        B("handle", (0.130, 0.016, 0.005), (-0.025, 0, 0.0025), rgba=col,
          mu=0.8),
        B("head", (0.015, 0.034, 0.007), (0.0475, 0, 0.0035), rgba=col,
          mu=0.8),
        B("jaw_l", (0.020, 0.0105, 0.007), (0.065, 0.01175, 0.0035),
          rgba=col, mu=0.8),
        B("jaw_r", (0.020, 0.0105, 0.007), (0.065, -0.01175, 0.0035),
          rgba=col, mu=0.8),
    ]


def hammer_pieces():
    wood = (0.72, 0.52, 0.30, 1.0)
    return [
        B("handle", (0.225, 0.026, 0.018), (-0.0275, 0, 0.011), rgba=wood,
          rho=700, mu=0.9),
        B("grip", (0.090, 0.030, 0.022), (-0.105, 0, 0.011), rgba=BLACK,
          rho=1100, mu=1.0),
        B("head", (0.022, 0.090, 0.022), (0.096, 0, 0.011), rgba=DARK_STEEL,
          rho=7800, mu=0.8),
    ]


def umbrella_pieces():
    navy = (0.08, 0.12, 0.35, 1.0)
    return [
        cyl_x("handle", 0.015, -0.160, -0.080, BLACK, rho=600, mu=1.0),
        cyl_x("canopy", 0.025, -0.080, 0.050, navy, rho=400, mu=0.9),
        cyl_x("canopy_tip", 0.018, 0.050, 0.110, navy, rho=400, mu=0.9),
        cyl_x("ferrule", 0.004, 0.110, 0.135, (0.7, 0.7, 0.72, 1.0),
              rho=1200, mu=0.8),
        # Closing strap round the canopy.
        cyl_x("strap", 0.0255, 0.000, 0.012, (0.05, 0.07, 0.20, 1.0),
              rho=400, mu=0.9),
    ]


# name: (pieces, mass kg, size_min, size_max (m, x y z), low_contrast,
#        (pieces a parallel gripper takes, what they are), description)
OBJECTS = [
    ("tape", tape_pieces, 0.080, (0.095, 0.095, 0.025), (0.105, 0.105, 0.035),
     True, (["seg00"], "the ring wall, one finger in the hole"),
     "roll of office tape: ring of 16 boxes, outer diameter 0.10 m, hole "
     "0.075 m, height 0.03 m; grey-beige, low contrast on the table"),
    ("screwdriver", screwdriver_pieces, 0.055, (0.18, 0.025, 0.025),
     (0.22, 0.035, 0.035), False, (["handle"], "the handle"),
     "screwdriver lying flat: yellow handle 0.03 m x 0.1 m, steel shaft"),
    ("glue", glue_pieces, 0.035, (0.09, 0.02, 0.02), (0.11, 0.03, 0.03),
     False, (["tube"], "the tube"), "glue stick lying on its side, 0.025 x 0.10 m"),
    ("mouse", mouse_pieces, 0.085, (0.10, 0.055, 0.03), (0.12, 0.065, 0.04),
     False, (["shell", "sole"], "the body, across"), "computer mouse: sole + ellipsoid shell"),
    ("pliers", pliers_pieces, 0.200, (0.17, 0.05, 0.010), (0.21, 0.09, 0.02),
     False, (["pivot", "jaw_base"], "the head (pivot and jaws)"),
     "pliers (pincher) lying flat: steel jaws and pivot, two red-gripped "
     "handles with a gap between them"),
    ("scissors", scissors_pieces, 0.070, (0.15, 0.06, 0.006),
     (0.19, 0.08, 0.010), False, (["blade_lower", "blade_upper"], "the closed blades"),
     "scissors lying flat: two blue finger loops with holes, steel blades"),
    ("stapler", stapler_pieces, 0.180, (0.14, 0.035, 0.045),
     (0.16, 0.045, 0.055), True, (["base", "hinge", "arm"], "the body, across"),
     "stapler 0.15 x 0.04 x 0.05 m, light grey, low contrast on the table"),
    ("flashlight", flashlight_pieces, 0.120, (0.14, 0.035, 0.035),
     (0.16, 0.045, 0.045), False, (["body"], "the body tube"),
     "flashlight lying on its side: 0.03 m body, 0.04 m head"),
    ("clip", clip_pieces, 0.022, (0.045, 0.045, 0.018), (0.055, 0.065, 0.028),
     False, (["bottom", "spine", "top"], "the plate body"),
     "binder clip: hollow triangular prism of thin plates, wire handles "
     "folded back"),
    ("pen", pen_pieces, 0.012, (0.13, 0.009, 0.009), (0.15, 0.015, 0.016),
     False, (["barrel"], "the barrel"), "pen 0.011 m x 0.14 m with a clip"),
    ("wrench", wrench_pieces, 0.130, (0.15, 0.025, 0.004),
     (0.18, 0.04, 0.010), False, (["handle"], "the flat handle"),
     "open-end wrench lying flat: flat handle, jaw with a 13 mm opening"),
    ("hammer", hammer_pieces, 0.420, (0.22, 0.08, 0.018), (0.27, 0.10, 0.026),
     False, (["handle", "grip"], "the handle"),
     "small hammer lying flat: wooden handle, rubber grip, steel head"),
    ("umbrella", umbrella_pieces, 0.330, (0.25, 0.045, 0.045),
     (0.30, 0.055, 0.055), False, (["canopy"], "the folded canopy"),
     "folded umbrella lying on its side, 0.05 m x 0.295 m"),
]


def object_hole_points(name, pieces):
    """Points that must lie outside the collision geometry (holes, gaps)."""
    if name == "tape":
        return [("centre of the hole", (0.0, 0.0, 0.015))]
    if name == "scissors":
        # Centres of both finger loops, at half the loop thickness.
        pts = []
        for nm in ("l", "r"):
            front = next(q for q in pieces if q.name == f"loop_{nm}_front")
            pts.append((f"loop {nm} centre",
                        (front.xyz[0] - 0.0195, front.xyz[1], 0.0035)))
        return pts
    if name == "pliers":
        # Between the two handles, near their ends.
        hx = next(q for q in pieces if q.name == "grip_l").xyz[0]
        return [("gap between the handles", (hx - 0.02, 0.0, 0.005))]
    if name == "clip":
        # Inside the hollow prism.
        sp = next(q for q in pieces if q.name == "bottom")
        return [("inside the prism", (sp.xyz[0], sp.xyz[1] - 0.004, 0.006))]
    if name == "wrench":
        jl = next(q for q in pieces if q.name == "jaw_l")
        return [("between the jaws", (jl.xyz[0], 0.0, 0.0035))]
    return []


def rgba_hex(rgba):
    return "#" + "".join(f"{int(round(255 * c)):02x}" for c in rgba[:3])


def object_sdf(name, pieces, mass, description, low_contrast):
    out = HEADER
    out += (f"<!--\n  {name}: {description}.\n"
            f"  One free body (link `{name}`), {fmt(mass)} kg. Model origin at "
            "the bottom centre of the\n  resting footprint (z up): place it at "
            "the table-top height to rest on the table.\n")
    if low_contrast:
        out += ("  LOW CONTRAST: its colour is close to the table top's light "
                "warm grey\n  (as in the paper's Fig. 4 case).\n")
    out += "-->\n"
    out += '<sdf version="1.10" xmlns:drake="http://drake.mit.edu">\n'
    out += f'  <model name="{name}">\n'
    out += link_xml(name, pieces, mass)
    out += "  </model>\n</sdf>\n"
    return out


def build_objects():
    files = {}
    rows = []
    yaml = ["# Generated by models/generate_models.py. Objects of the paper, "
            "one SDFormat model each.",
            "# Sizes are the axis-aligned bounding box of the collision "
            "geometry in the model frame",
            "# (x = long axis, z up; origin at the bottom centre of the "
            "footprint). size_min/size_max",
            "# are the documented realistic ranges. Colour is the dominant "
            "visual colour (sRGB).",
            f"# Table top colour: {rgba_hex(TABLE_COLOUR)} "
            f"(rgba {fmts(TABLE_COLOUR)}).",
            "# Low-contrast objects (colour close to the table top): tape, "
            "stapler.",
            "objects:"]
    for (name, fn, mass, smin, smax, low, grasp, desc) in OBJECTS:
        pieces = fn()
        for p in pieces:
            p.hydro = "rigid"
            p.stiffness = POINT_STIFFNESS
            p.dissipation = POINT_DISSIPATION
        lo, hi = bounds(pieces)
        shift = (-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2])
        pieces = [p.shifted(shift) for p in pieces]
        lo, hi = bounds(pieces)
        size = hi - lo
        assert abs(lo[2]) < 1e-9, name
        for k in range(3):
            assert smin[k] <= size[k] <= smax[k], (name, k, size, smin, smax)
        holes = object_hole_points(name, pieces)
        glo, ghi = bounds([p for p in pieces if p.name in grasp[0]])
        gw = min(ghi[0] - glo[0], ghi[1] - glo[1])
        assert gw < 0.09, (name, gw)
        files[f"objects/{name}.sdf"] = object_sdf(name, pieces, mass, desc,
                                                 low)
        # Dominant colour: the colour of the largest visual volume.
        vol = {}
        for p in pieces:
            vol[p.rgba] = vol.get(p.rgba, 0.0) + p.volume()
        main = max(vol, key=lambda c: vol[c])
        yaml += [
            f"  - name: {name}",
            f"    file: package://fgm_drake_models/objects/{name}.sdf",
            f"    body: {name}",
            f"    mass: {fmt(mass)}",
            f"    size: [{', '.join(fmt(round(v, 5)) for v in size)}]",
            f"    size_min: [{', '.join(fmt(v) for v in smin)}]",
            f"    size_max: [{', '.join(fmt(v) for v in smax)}]",
            f"    colour: \"{rgba_hex(main)}\"",
            f"    colour_rgba: [{', '.join(fmt(v) for v in main)}]",
            f"    low_contrast: {'true' if low else 'false'}",
            f"    grasp_pieces: [{', '.join(grasp[0])}]",
            f"    grasp_width: {fmt(round(gw, 5))}  # {grasp[1]}",
            f"    pieces: {len(pieces)}",
            f"    description: \"{desc}\"",
        ]
        rows.append(f"| {name}{' (low contrast)' if low else ''} | "
                    f"{fmt(mass)} | "
                    f"{', '.join(f'{v:.3f}' for v in size)} | "
                    f"{rgba_hex(main)} | {fmt(round(gw, 4))} |")
        if holes:
            yaml.append("    free_points:  # must lie outside the collision "
                        "geometry (holes, gaps)")
            for label, pt in holes:
                yaml.append(f"      - {{label: \"{label}\", "
                            f"xyz: [{', '.join(fmt(round(v, 6)) for v in pt)}]}}")
    files["objects/objects.yaml"] = "\n".join(yaml) + "\n"
    return files, rows
