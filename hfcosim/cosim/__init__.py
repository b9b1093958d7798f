"""Co-simulation core: components with named ports, the fixed-step master, the component
registry, the builder that turns a resolved config into a checked system, the monitor
base and the run-folder writers.

Imports the config schemas and the errors; it names the component classes of the
registry by import path only, so it never imports the components themselves.
"""

from .component import Component
from .master import Connection, RunResult, System, parse_connection

__all__ = ["Component", "Connection", "RunResult", "System", "parse_connection"]
