"""Put the package's executables where ``ros2 run`` looks: ``<prefix>/lib/emva_ros/``.

colcon does this through setup.cfg; a pip install into a venv puts console scripts in
``bin/`` instead, which ros2run never searches. ``python -m emva_ros.tools.install`` writes a
launcher per console script into ``<sys.prefix>/lib/emva_ros/`` (same interpreter, same
entry point). The names come from the installed package metadata (setup.py's list).
It also compiles all of core.dynamics once (the plant's equations and the magnet inversions
the controller asks), so that no node pays numba's compile time.
"""
from __future__ import annotations

import stat
import sys
from importlib.metadata import distribution
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from emva_ros.core.params import PlantParams

PACKAGE = 'emva_ros'
LAUNCHER = """#!{python}
# emva_ros executable '{name}' (written by python -m emva_ros.tools.install)
import sys
from {module} import {func}
if __name__ == '__main__':
    sys.exit({func}())
"""


def executables() -> dict[str, str]:
    """name -> 'module:function' of the installed console scripts."""
    eps = distribution(PACKAGE).entry_points
    return {ep.name: ep.value for ep in eps if ep.group == 'console_scripts'}


def install(prefix: Path = Path(sys.prefix)) -> list[Path]:
    """Write the launchers; return their paths."""
    target = prefix / 'lib' / PACKAGE
    target.mkdir(parents=True, exist_ok=True)
    written = []
    for name, value in sorted(executables().items()):
        module, func = value.split(':')
        path = target / name
        path.write_text(LAUNCHER.format(python=sys.executable, name=name, module=module,
                                        func=func))
        path.chmod(path.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
        written.append(path)
    return written


def compile_dynamics(prefix: Path = Path(sys.prefix)) -> None:
    """Step a plant once and ask its magnet each question the controller asks: numba
    compiles all of ``core.dynamics`` into its cache (a node that compiled it itself could
    take a stop signal inside numba's compiler callbacks, which print the interrupt as an
    ignored exception's traceback). The plant file is the one this install put in
    ``<prefix>/share`` (not whatever an ament index on the environment would find first)."""
    from emva_ros.core.params import load_plant_params
    warm_dynamics(load_plant_params(prefix / 'share' / PACKAGE / 'config' / 'paper.yaml'))


def warm_dynamics(params: PlantParams) -> None:
    """Call every compiled function of ``core.dynamics`` once on ``params`` (numba
    compiles or loads it now, not later)."""
    from emva_ros.core.magnet import make_magnet
    from emva_ros.core.plant import Plant
    plant = Plant(params)
    plant.reset('closed', current_upper=9.0)
    plant.step(0.0, 0.0)
    plant.signals()
    magnet = make_magnet(params.magnet)
    magnet.current_and_force(0.01, 1e-3)
    magnet.flux(1.0, 1e-3)
    magnet.current_for_force(100.0, 1e-3)


if __name__ == '__main__':
    for p in install():
        print(p)
    compile_dynamics()
