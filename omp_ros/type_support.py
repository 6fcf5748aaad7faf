"""
Messages' type support, without the message generator's import.

A message class loads its C type support at its first use (every rclpy Node's first one: its
/parameter_events publisher) through ``rosidl_generator_py.import_type_support``; that
package's ``__init__`` also imports its message code generator (rosidl_parser and lark, its
grammar's parser): 20 ms of CPU in every process of a graph, for code no node runs.
``defer_generator()``, called before a process's first rclpy node, puts the package in place
with ``import_type_support`` alone; any other of its names (``generate_py``) runs the whole
package's ``__init__`` at its first use, as an import of it would have. Where the package is
laid out otherwise, or already imported, it is left as it is.
"""

from __future__ import annotations

import importlib.util
import sys

PACKAGE = 'rosidl_generator_py'
#: the module of PACKAGE that holds import_type_support
LOADER = f'{PACKAGE}.import_type_support_impl'


def defer_generator() -> None:
    """Give PACKAGE's ``import_type_support`` without the generator's import (see above)."""
    if PACKAGE in sys.modules:
        return
    spec = importlib.util.find_spec(PACKAGE)
    if spec is None or spec.loader is None:
        return
    package = importlib.util.module_from_spec(spec)  # its __init__ not run
    sys.modules[PACKAGE] = package
    try:
        loader = importlib.import_module(LOADER)
    except ImportError:
        del sys.modules[PACKAGE]
        return
    package.import_type_support = loader.import_type_support

    def whole(name: str):
        """Run the package's own ``__init__`` (the generator's import), then give ``name``."""
        del package.__getattr__
        spec.loader.exec_module(package)
        return getattr(package, name)

    package.__getattr__ = whole
