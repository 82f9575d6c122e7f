"""The physical facts the models are generated from and the simulation
reads back: one place for each (``models/generate_models.py`` writes the SDF
files from them; ``systems/station.py``, ``systems/motion.py``,
``systems/meshcat_view.py`` and the tests import them). All lengths [m].

Only the standard library, so ``python models/generate_models.py`` imports
it as a sibling module and the package as ``fgm_drake.models.dimensions``.
"""

# The table (models/table/table.sdf): its origin is on the floor below the
# middle of its top, welded at TABLE_WELD_XYZ in the world (the robot's base
# is the world origin, the robot faces +x).
TABLE_TOP_Z_M = 0.76
TABLE_TOP_SIZE_M = (0.60, 1.20, 0.04)  # x (depth), y (width), z (thickness)
TABLE_WELD_XYZ = (0.75, 0.20, 0.0)
# The top's extent in the world: x 0.45-1.05 m, y -0.40-0.80 m.
TABLE_TOP_X_M = (TABLE_WELD_XYZ[0] - TABLE_TOP_SIZE_M[0] / 2,
                 TABLE_WELD_XYZ[0] + TABLE_TOP_SIZE_M[0] / 2)
TABLE_TOP_Y_M = (TABLE_WELD_XYZ[1] - TABLE_TOP_SIZE_M[1] / 2,
                 TABLE_WELD_XYZ[1] + TABLE_TOP_SIZE_M[1] / 2)

# The bin cleared objects go into (models/bin/bin.sdf), welded on the table
# top beside the object region on the left arm's side (+y): outside x
# 0.51-0.81 m, y 0.455-0.705 m, 5.5 cm from the object region's edge (y 0.4 m).
BIN_OUTER_SIZE_M = (0.30, 0.25, 0.10)  # x, y, z outside
BIN_WALL_M = 0.01                      # wall thickness
# A floor thick enough that a thin object dropped in cannot pass through it
# in one 4 ms time step (a pen through a 4 mm floor was flung out).
BIN_FLOOR_M = 0.02
BIN_WELD_XYZ = (0.66, 0.58, TABLE_TOP_Z_M)

# The parallel gripper (models/baxter_like/baxter_like.sdf), in its base frame.
PALM_SIZE_M = (0.05, 0.15, 0.029)
PAD_SIZE_M = (0.0135, 0.010, 0.09)  # x (width), y (thickness), z (length)
PAD_Z0_M = 0.030                    # pads start 1 mm above the palm
FINGER_STROKE_M = 0.05              # each finger's travel from closed
FINGER_SPEED_LIMIT_M_PER_S = 0.2    # each finger joint's velocity limit
