"""The planners a batch can compare on the same trials, free of pydrake so
the command line offers them without loading Drake: the paper's (``fgm``),
the single Gaussian (K = 1 always) and the exhaustive sliding-window search
(``fgm_drake.systems.trials.planner_scenario`` says what each changes)."""

PLANNERS = ("fgm", "single_gaussian", "exhaustive")
