"""PyBullet force simulation: scenes (phantoms, meshes, anny and SMPL-X bodies with scanning
regions), probes, a free rig or a 7-DoF arm under hybrid force control, wrist force/torque
sensing, ground-truth normals, offscreen rendering. The lowest layer: imports neither ``rusopt_mobo`` nor ``imaging``."""


def _one_line_interrupt_at_start_up() -> None:
    """Make Ctrl-C while a ``python -m sim.X`` (``studies.X``, ``imaging.X``) command imports
    end with one line and exit code 130, as it does once the command runs (``sim.cli.run_cli``).

    The imports (torch, BoTorch, PyBullet) take a second or two, before any handler of the
    command exists, and an interrupt there printed importlib's traceback. Only a ``-m`` launch is
    touched (``sys.argv[0]`` is ``"-m"`` while its package is imported); ``import sim`` is not.
    """
    import sys

    if sys.argv[:1] != ["-m"]:
        return
    argv = getattr(sys, "orig_argv", [])
    module = argv[argv.index("-m") + 1] if "-m" in argv[:-1] else "the command"
    default = sys.excepthook

    def hook(kind, value, traceback):
        if issubclass(kind, KeyboardInterrupt):
            print(f"python -m {module}: interrupted", file=sys.stderr)
            sys.stderr.flush()
            import os

            os._exit(130)
        default(kind, value, traceback)

    sys.excepthook = hook


_one_line_interrupt_at_start_up()
