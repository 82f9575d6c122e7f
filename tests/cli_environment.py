"""The environment the tests start ``fgm-drake`` in, so that what the
command prints does not depend on the machine: the C library's malloc
(``FGM_DRAKE_MALLOC=system``: no restart with tcmalloc, no note about it),
nothing preloaded. Tests of the allocator itself choose their own
(tests/test_allocator.py)."""

from fgm_drake import allocator


def cli_environment(malloc: str = "system", **extra: str) -> dict[str, str]:
    """This process's environment for a child command, with
    ``FGM_DRAKE_MALLOC=malloc``, without ``LD_PRELOAD``, and ``extra`` set."""
    return {**allocator.child_environment(malloc), **extra}
