"""Test-wide settings.

The suite builds hundreds of model variants; compiling each to C would cost far more
than it saves, so tests run CasADi's virtual machine unless a test switches the
compiled path on itself (tests/test_compiled.py does, with its own cache directory).
"""

import os

os.environ.setdefault("TETHER_OCP_COMPILE", "0")
