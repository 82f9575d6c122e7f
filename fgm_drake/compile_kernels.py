"""``python -m fgm_drake.compile_kernels``: compiles the planner's numba
kernels into numba's cache once, so no later process's first plan waits for
it (``make`` runs this after installing)."""

from fgm_drake.kernels import compile_kernels

if __name__ == "__main__":
    print("fgm_drake: compiling the planner's numba kernels (once per environment) ...",
          flush=True)
    print(f"fgm_drake: kernels ready in {compile_kernels():.1f} s")
