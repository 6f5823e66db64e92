# SPDX-License-Identifier: GPL-3.0-or-later
"""matplotlib for the benchmarks' pictures: a development-only dependency.

Never imported by the extension; ``make benchmarks`` / ``make growth``
install it into the project venv. Without it the benchmarks still print
their tables and say why there is no picture.
"""

import os
import sys


def pyplot(what, log=print):
    """``matplotlib.pyplot`` on the Agg backend, or None (logged) when matplotlib is missing."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import matplotlib.ticker  # noqa: F401  (plt users reach it as matplotlib.ticker)
    except ImportError:
        log(f"(no {what}: matplotlib is not installed in {sys.executable}; "
            "`python -m pip install matplotlib`)")
        return None
    return plt


def save(fig, path, what, log=print):
    """Write ``fig`` to ``path`` (folders made), close it, log and return the path."""
    import matplotlib.pyplot as plt
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    log(f"  {what}: {path}")
    return path
