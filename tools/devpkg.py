# SPDX-License-Identifier: GPL-3.0-or-later
"""Make the checkout importable as the package ``transient_embeddings``.

The extension's package name is its id; a checkout directory can have any
name, so tests, benchmarks and demos load it under the id with this helper.
Importing the root package does not import bpy (that happens in register()).
"""

import importlib.util
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NAME = "transient_embeddings"


def load():
    """Import and return the package (idempotent)."""
    if NAME in sys.modules:
        return sys.modules[NAME]
    spec = importlib.util.spec_from_file_location(
        NAME, os.path.join(ROOT, "__init__.py"), submodule_search_locations=[ROOT])
    module = importlib.util.module_from_spec(spec)
    sys.modules[NAME] = module
    spec.loader.exec_module(module)
    return module


def pytest_configure(config):
    """pytest plugin (``-p devpkg`` in pytest.ini): docstring examples run on the package.

    ``pytest --doctest-modules core`` imports each file under its name in the
    checkout (``core.lattice``).  Listing the package's own modules under
    those names first makes pytest use them, so an example that imports
    ``transient_embeddings.core`` meets the same classes as the module it
    documents, and no module is imported twice.
    """
    if not config.getoption("doctestmodules", False):
        return
    import importlib
    import pkgutil
    package = load()
    core = importlib.import_module(package.__name__ + ".core")
    # pytest names a file ``core.x``, or ``<checkout>.core.x`` when the checkout's
    # folder name is an identifier (the checkout holds an __init__.py)
    prefixes = ["core"]
    folder = os.path.basename(ROOT)
    if folder.isidentifier() and folder != package.__name__:
        sys.modules.setdefault(folder, package)
        prefixes.append(f"{folder}.core")
    for prefix in prefixes:
        sys.modules.setdefault(prefix, core)
        for info in pkgutil.iter_modules(core.__path__):
            sys.modules.setdefault(f"{prefix}.{info.name}",
                                   importlib.import_module(f"{core.__name__}.{info.name}"))
