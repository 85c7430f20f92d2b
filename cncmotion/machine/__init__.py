"""Machine definitions: YAML -> validated ``Machine`` (joints, limits, period, TCP codes, kinematics).

    load_machine(path_or_shipped_name) -> Machine
    shipped_machines() -> [(name, path), ...]
"""

from .loader import load_machine, machine_dirs, resolve_machine_path, shipped_machines
from .machine import Machine

__all__ = ["Machine", "load_machine", "machine_dirs", "resolve_machine_path", "shipped_machines"]
