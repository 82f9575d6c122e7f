"""The planners a batch can compare on the same trials, free of pydrake so
the command line offers them without loading Drake.

Ours run through the station's own planner ports: the paper's (``fgm``), the
single Gaussian (K = 1 always) and the exhaustive sliding-window search
(``fgm_drake.systems.trials.planner_scenario`` says what each changes). The
peers run through the common interface (``fgm_drake.systems.grasp_planners``):
the course's antipodal sampler and Contact-GraspNet (``make peers``)."""

STATION_PLANNERS = ("fgm", "single_gaussian", "exhaustive")
PEER_PLANNERS = ("antipodal", "contact_graspnet")
PLANNERS = (*STATION_PLANNERS, *PEER_PLANNERS)
